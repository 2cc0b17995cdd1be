"""Planning figures: success per method, path length against the grid optimum, plan time.

    python bench/bench_planning.py [--repeats N]

1. Outcome of every method on every shipped scenario (configs/*.toml with a [mission]), run
   as `groundstation plan` does (sensing and re-planning), and the success count per method.
2. Mean length of the reached paths relative to the grid-optimal length: the shortest
   8-connected path over the full map (unknown obstacles included) at 0.025 m, keeping the
   safety margin (the straight line when that is clear). An any-angle path can be shorter
   than that (ratio < 1).
3. Time per global plan (`plan_path`, method mpfm+global, all obstacles known) of the Fig. 9
   rooms, beside a grid-sampled potential-field baseline measured in the same run: the MPFM
   potential and force evaluated on every free node of the same grid, which is what a
   planner descending a sampled field needs before it takes its first step.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import duration, median_s, versus
from groundstation.config import read_toml
from groundstation.planning.global_route import Grid, global_route
from groundstation.planning.mpfm import mpfm_position_force, mpfm_potential
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import METHODS
from groundstation.planning.planner import plan_path
from groundstation.planning.scenario_navigation import navigate_scenario
from groundstation.scenario import Scenario, load_scenario

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
REFERENCE_RESOLUTION_M = 0.025


def grid_optimal_m(scenario: Scenario) -> float | None:
    params = dataclasses.replace(scenario.planner, grid_resolution_m=REFERENCE_RESOLUTION_M,
                                 route_clearance_m=REFERENCE_RESOLUTION_M / 2)
    workspace = Workspace.build(scenario.room, scenario.obstacles, params.safety_margin_m,
                                params.obstacle_spacing_m)
    route = global_route(workspace, np.array(scenario.mission.start),
                         np.array(scenario.mission.goal), params)
    return None if route is None else route.grid_length_m


def outcomes(scenarios: list[Scenario]) -> None:
    print("1. outcomes (replans) per scenario and method")
    print(f"   {'scenario':<26}" + "".join(f"{m:>22}" for m in METHODS))
    reached = dict.fromkeys(METHODS, 0)
    ratios: dict[str, list[float]] = {m: [] for m in METHODS}
    for scenario in scenarios:
        reference = grid_optimal_m(scenario)
        cells = []
        for method in METHODS:
            navigation = navigate_scenario(scenario, method)
            cells.append(f"{navigation.outcome} ({navigation.replans})")
            if navigation.reached:
                reached[method] += 1
                if reference:
                    ratios[method].append(navigation.path_length_m / reference)
        print(f"   {Path(scenario.source).stem:<26}" + "".join(f"{c:>22}" for c in cells))
    solvable = sum(grid_optimal_m(s) is not None for s in scenarios)
    print(f"\n   success count over {len(scenarios)} scenarios ({solvable} solvable):")
    for method in METHODS:
        print(f"   {method:<12} {reached[method]:>2} / {len(scenarios)}")
    print("\n2. mean path length / grid-optimal length (8-connected at "
          f"{REFERENCE_RESOLUTION_M} m), reached runs only")
    for method in METHODS:
        values = ratios[method]
        mean = f"{statistics.mean(values):.3f}" if values else "n/a"
        print(f"   {method:<12} {mean}  over {len(values)} runs")


def time_room(scenario: Scenario, repeats: int) -> None:
    params = scenario.planner
    workspace = Workspace.build(scenario.room, scenario.obstacles, params.safety_margin_m,
                                params.obstacle_spacing_m)
    start, goal = np.array(scenario.mission.start), np.array(scenario.mission.goal)
    grid = Grid.over(workspace, params)
    free = grid.positions[grid.free]

    def baseline() -> None:
        mpfm_potential(free, goal, workspace.points, params)
        mpfm_position_force(free, goal, workspace.points, params)

    baseline_s = median_s(baseline, repeats, warm=True)
    route_s = median_s(partial(global_route, workspace, start, goal, params), repeats, warm=True)
    print(f"   {Path(scenario.source).stem}: grid {grid.free.shape[0]} x {grid.free.shape[1]} "
          f"nodes, {int(grid.free.sum())} free, {len(workspace.points)} point obstacles")
    print(f"     baseline, field sampled on the free grid nodes: {duration(baseline_s):>10}")
    print(f"     global route alone (grid Dijkstra + pulling):   {duration(route_s):>10}")
    for method in METHODS:
        plan = partial(plan_path, scenario.room, scenario.obstacles, scenario.mission.start,
                       scenario.mission.goal, params, method)
        print("     " + versus(f"plan_path {method}", median_s(plan, repeats, warm=True),
                                "baseline", baseline_s, width=24))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    # Every scenario file in configs/ (those with a mission; default.toml has none).
    scenarios = [load_scenario(p) for p in sorted(CONFIGS.glob("*.toml"))
                 if "mission" in read_toml(p)]
    outcomes(scenarios)
    print(f"\n3. time per plan, median of {args.repeats} (all obstacles known)")
    for scenario in scenarios:
        if Path(scenario.source).stem.startswith("fig9"):
            time_room(scenario, args.repeats)


if __name__ == "__main__":
    main()
