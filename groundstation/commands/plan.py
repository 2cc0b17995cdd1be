"""`groundstation plan`: plan a scenario's mission and report how it went.

Runs the planner on a scenario file (docs/scenario-format.md) with its obstacles known and
unknown, sensing and re-planning as in Fig. 8, and prints the outcome; `--json` prints one
JSON object instead and `--png` draws the room. The exit status is 0 whatever the outcome
(not reaching the goal is a result); a bad file or argument exits 2.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from groundstation.planning.params import METHODS
from groundstation.planning.replanning import Navigation
from groundstation.planning.scenario_navigation import navigate_scenario
from groundstation.plots.room import PathLayer, room_figure, save_figure
from groundstation.scenario import Scenario, load_planner_defaults, load_scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", type=Path, help="scenario file (TOML)")
    parser.add_argument("--method", choices=METHODS,
                        help="planning method (default: the scenario's planner.method)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--png", type=Path, metavar="FILE", help="draw the room to FILE")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="a TOML file whose [planner] table replaces the built-in "
                        "defaults (the scenario's own [planner] still overrides it)")


def run(args: argparse.Namespace) -> int:
    base = load_planner_defaults(args.config) if args.config is not None else None
    scenario = load_scenario(args.scenario, base_planner=base)
    method = args.method or scenario.planner.method
    began = time.perf_counter()
    navigation = navigate_scenario(scenario, method)
    compute_ms = (time.perf_counter() - began) * 1e3
    if args.png is not None:
        _draw(args.png, scenario, navigation, method)
    if args.json:
        print(json.dumps(report(navigation, compute_ms)))
    else:
        print(f"{scenario.name} ({scenario.source}), {method}: {navigation.outcome} - "
              f"{navigation.reason}")
        print(f"  path {navigation.path_length_m:.2f} m in {navigation.steps} steps, "
              f"{navigation.replans} re-plan(s), least clearance "
              f"{navigation.min_clearance_m:.3f} m, {compute_ms:.1f} ms")
    return 0


def report(navigation: Navigation, compute_ms: float) -> dict[str, Any]:
    """The `--json` object."""
    return {
        "outcome": navigation.outcome,
        "reached": navigation.reached,
        "path_length_m": round(navigation.path_length_m, 4),
        "replans": navigation.replans,
        "min_clearance_m": round(navigation.min_clearance_m, 4),
        "compute_ms": round(compute_ms, 3),
        "steps": navigation.steps,
        "path": [[round(x, 4), round(y, 4)] for x, y in navigation.path],
    }


def _draw(path: Path, scenario: Scenario, navigation: Navigation, method: str) -> None:
    unknown = scenario.unknown_indices
    layers = [PathLayer(plan.waypoints, "superseded") for plan in navigation.plans[:-1]]
    layers.append(PathLayer(navigation.path, "designed", "path"))
    if len(navigation.plans) > 1:
        layers[0] = PathLayer(navigation.plans[0].waypoints, "superseded", "first plan")
    figure = room_figure(scenario, sensed={unknown[i] for i in navigation.sensed},
                         paths=layers, replan_points=navigation.replan_points,
                         title=f"{scenario.name} - {method}: {navigation.outcome}")
    save_figure(figure, path, dpi=figure.dpi, format="png")
