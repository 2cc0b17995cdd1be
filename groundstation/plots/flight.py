"""The flight figure, like the paper's Fig. 14, drawn from a flight log's records.

On the room figure of `plots.room` (walls, known obstacles red, unknown ones black until
sensed and orange after, every safety region yellow): the designed path in black (each plan
up to where the next one took over; the abandoned rest of a plan grey, dashed), the flown
path as the ground station estimated it in blue, the emulator's true path in green when the
log has it, the re-plan points, and the obstacle boxes the range sensor found (orange
outlines: what the planner avoided).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.patches import Rectangle

from groundstation.errors import InputError
from groundstation.flight.navigator import touched_unknown
from groundstation.flight.obstacle_map import Box
from groundstation.flight.tick_io import AIRBORNE
from groundstation.planning.geometry import Point
from groundstation.plots.room import SENSED_RGB, PathLayer, room_figure, save_figure
from groundstation.runtime.records import scenario_from_snapshot
from groundstation.scenario import Scenario

AIRBORNE_NAMES = frozenset(p.value for p in AIRBORNE)


def _point(xy: Sequence[float]) -> Point:
    return (float(xy[0]), float(xy[1]))


def _designed_layers(paths: Sequence[Sequence[Point]]) -> list[PathLayer]:
    """Each plan up to the vertex nearest the next plan's start (black); the rest grey."""
    layers: list[PathLayer] = []
    flown: list[Point] = []
    for i, path in enumerate(paths):
        if i + 1 < len(paths):
            start = np.array(paths[i + 1][0])
            cut = int(np.argmin(np.hypot(*(np.array(path) - start).T))) + 1
            flown.extend(path[:cut])
            layers.append(PathLayer(list(path[cut - 1:]), "superseded",
                                    "abandoned plan" if i == 0 else None))
        else:
            flown.extend(path)
    layers.append(PathLayer(flown, "designed", "designed path"))
    return layers


def flight_layers(records: Sequence[Mapping[str, Any]]) -> tuple[
        list[PathLayer], list[Point], list[Box]]:
    """The paths to draw, the re-plan points and the sensed boxes of a log."""
    paths = [[_point(p) for p in r["waypoints"]] for r in records if r["kind"] == "path"]
    replans = [_point(r["waypoints"][0]) for r in records
               if r["kind"] == "path" and r["reason"] == "replan"]
    flown = [(t["estimate"]["x_m"], t["estimate"]["y_m"]) for t in records
             if t["kind"] == "tick" and t.get("estimate") and t["phase"] in AIRBORNE_NAMES
             and t["estimate"]["x_m"] is not None and t["estimate"]["y_m"] is not None]
    truth = [(r["x_m"], r["y_m"]) for r in records if r["kind"] == "truth"]
    layers = _designed_layers(paths) if paths else []
    if truth:  # under the estimate, which covers it where the two agree
        layers.append(PathLayer(truth, "truth", "true path"))
    layers.append(PathLayer(flown, "flown", "flown (estimate)"))
    obstacles = [r for r in records if r["kind"] == "obstacles"]
    sensed = [Box(**b) for b in obstacles[-1]["sensed"]] if obstacles else []
    return layers, replans, sensed


def save_flight_png(path: str | Path, records: Sequence[Mapping[str, Any]], *,
                    size_px: tuple[int, int] = (800, 860), dpi: int = 100) -> None:
    """Write the flight figure of a log's `records` as a PNG."""
    header = next((r for r in records if r["kind"] == "header"), None)
    if header is None:
        raise InputError(f"{path}: the flight log has no header record")
    scenario: Scenario = scenario_from_snapshot(header["scenario"], str(path))
    end: Mapping[str, Any] = next((r for r in reversed(records) if r["kind"] == "end"), {})
    layers, replans, sensed = flight_layers(records)
    cell_m = float(header.get("runtime", {}).get("obstacle_map", {}).get("cell_m", 0.1))
    title = (f"{scenario.name}: {end.get('outcome') or 'interrupted'}, "
             f"{end.get('replans', 0)} re-plan(s)")
    figure = room_figure(scenario, size_px=size_px, dpi=dpi,
                         sensed=touched_unknown(scenario, sensed, cell_m), paths=layers,
                         replan_points=replans, title=title)
    ax = figure.axes[0]
    for box in sensed:
        ax.add_patch(Rectangle((box.x_m, box.y_m), box.width_m, box.depth_m, fill=False,
                               edgecolor=SENSED_RGB, linewidth=1.2, linestyle="--", zorder=4.5))
    save_figure(figure, path, dpi=dpi, format="png")
