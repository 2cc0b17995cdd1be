"""Control: lockstep closed-loop speed, tracking figures, and the paper's x loop.

Prints, from one run:
- the wall time of the lockstep closed loop (`simulate_follow`: follower, eq. (7), four PDs
  and four plants at 15 Hz) per simulated second, beside the baseline of stepping the four
  bare plants for as many ticks in the same run; the ratio is closed loop over baseline, and
  the real-time factor is simulated seconds per wall second;
- tracking on configs/paths/square.toml and fig14_path.toml at their default speed (and at
  0.2 and 0.5 m/s): RMS and maximum path error, the overshoot at each sharp bend, the time
  to complete beside the path's length over its speed;
- the same flights with the paper's structure: without the path feed-forward (the PD on Tar
  alone), and the paper's follower taken literally (Tar towards the planner's next waypoint,
  no reference point, the next waypoint taken when within 5 cm), on the planner's waypoints;
- the tune figures of the paper's x controller as built (15 Hz, hold, derivative filter) and
  in the continuous view of FRTool (no hold, no filter).

Usage: python bench/bench_control.py [--repeats R]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import elapsed_s, timed, versus
from groundstation.control.closed_loop import simulate_follow
from groundstation.control.compensation import compensate
from groundstation.control.params import ControlParams, FollowerParams
from groundstation.control.path import WaypointPath, load_path
from groundstation.control.pd import DiscretePd
from groundstation.control.plant import DiscretePlant, PlantParams, position_plant
from groundstation.control.polyline import Polyline
from groundstation.control.tracking import tracking_report
from groundstation.control.tuning import analyse_loop, loop_delay_s, regulated_plant

PATHS = Path(__file__).resolve().parent.parent / "configs" / "paths"


def bare_plants_s(ticks: int, params: ControlParams, plant: PlantParams) -> float:
    """Wall time of stepping the four plants `ticks` times with fixed commands."""
    dt = params.loop_period_s
    axes = (position_plant(plant.x), position_plant(plant.y), plant.altitude, plant.yaw)
    plants = [DiscretePlant(axis, dt) for axis in axes]

    def step_all() -> None:
        for _ in range(ticks):
            for p in plants:
                p.step(0.01)

    return elapsed_s(step_all)


def speed(path: WaypointPath, params: ControlParams, plant: PlantParams, repeats: int) -> None:
    closed, bare, simulated = [], [], 0.0
    for _ in range(repeats):
        trajectory, closed_s = timed(lambda: simulate_follow(path, params, plant))
        closed.append(closed_s)
        bare.append(bare_plants_s(len(trajectory.times_s), params, plant))
        simulated = float(trajectory.times_s[-1]) + params.loop_period_s
    per_s, base_per_s = min(closed) / simulated, min(bare) / simulated
    print(versus("closed loop, per simulated s", per_s, "bare plants", base_per_s, width=30))
    print(f"real-time factor of the closed loop {1.0 / per_s:6.0f}")


def report(label: str, path: WaypointPath, params: ControlParams, plant: PlantParams) -> None:
    trajectory = simulate_follow(path, params, plant)
    r = tracking_report(trajectory, path)
    bends = ", ".join(f"{b.angle_deg:.0f} deg {b.overshoot_m * 100:.1f}" for b in r.bends)
    done = f"{r.time_to_complete_s:.1f} s" if r.time_to_complete_s is not None else "not done"
    print(f"{label:<34} RMS {r.rms_path_error_m * 100:5.2f} cm  max {r.max_path_error_m * 100:5.2f}"
          f" cm  time {done:>9} (length/speed {r.path_length_m / path.speed_mps:5.1f} s)"
          f"  bends [cm]: {bends}")


def literal_paper_follower(path: WaypointPath, params: ControlParams, plant: PlantParams,
                           timeout_s: float = 120.0) -> None:
    """Eq. (7) towards the planner's next waypoint and the PDs of eq. (8), nothing else."""
    dt = params.loop_period_s
    forward = DiscretePlant(position_plant(plant.x), dt)
    left = DiscretePlant(position_plant(plant.y), dt)
    pd_x, pd_y = DiscretePd(params.pd_x, dt), DiscretePd(params.pd_y, dt)
    waypoints = np.array(path.waypoints)
    line = Polyline(path.waypoints)
    target, positions, done = 1, [], math.nan
    for k in range(int(timeout_s / dt)):
        p = waypoints[0] + np.array([forward.output, left.output])
        v = np.array([forward.rate, left.rate])
        positions.append(p)
        while target < len(waypoints) - 1 and np.hypot(*(p - waypoints[target])) < 0.05:
            target += 1
        if (target == len(waypoints) - 1 and np.hypot(*(p - waypoints[-1])) < 0.05
                and np.hypot(*v) < 0.05):
            done = k * dt
            break
        tar = compensate(tuple(p), tuple(waypoints[target - 1]), tuple(waypoints[target]),
                         params.compensation).target_xy_m
        forward.step(pd_x.update(tar[0], measured_rate=float(v[0])))
        left.step(pd_y.update(tar[1], measured_rate=float(v[1])))
    xy = np.array(positions)
    errors = line.distances_m(xy)
    top_speed = np.hypot(*np.diff(xy, axis=0).T).max() / dt
    covered = line.project(xy[-1], 0.0, line.length_m).arc_m / line.length_m
    outcome = (f"time {done:7.1f} s" if math.isfinite(done)
               else f"not done after {timeout_s:.0f} s, {covered:.0%} of the path")
    print(f"{'paper follower, literal':<34} RMS {np.sqrt(np.mean(errors**2)) * 100:5.2f} cm  max "
          f"{errors.max() * 100:5.2f} cm  {outcome}  (top speed {top_speed:.2f} m/s)")


def tune_figures(params: ControlParams, plant: PlantParams) -> None:
    x = regulated_plant("x", plant)
    as_built = analyse_loop(x, params.pd_x, loop_delay_s(x, params.loop_period_s),
                            params.pade_order)
    frtool = analyse_loop(x, dataclasses.replace(params.pd_x, derivative_filter_s=0.0),
                          x.delay_s, params.pade_order)
    for label, f in (("C_x as built (15 Hz)", as_built), ("C_x continuous (FRTool view)", frtool)):
        print(f"{label:<30} PM {f.phase_margin_deg:5.1f} deg  GM {f.gain_margin:4.2f} "
              f"({f.gain_margin_db:4.1f} dB)  wc {f.crossover_rad_s:4.2f} rad/s  rise "
              f"{f.rise_time_s:4.2f} s  overshoot {f.overshoot_pct:4.1f} %  settling "
              f"{f.settling_time_s:4.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    args = parser.parse_args()
    params, plant = ControlParams(), PlantParams()
    paths = {name: load_path(PATHS / f"{name}.toml") for name in ("square", "fig14_path")}

    print("== lockstep closed loop, fig14_path at 0.3 m/s")
    speed(paths["fig14_path"], params, plant, args.repeats)
    for name, path in paths.items():
        print(f"== tracking, {name}")
        report(f"default ({path.speed_mps} m/s)", path, params, plant)
        for mps in (0.2, 0.5):
            report(f"at {mps} m/s", dataclasses.replace(path, speed_mps=mps), params, plant)
        hold = dataclasses.replace(params, follower=FollowerParams(yaw_mode="hold"))
        report("yaw_mode = hold", path, hold, plant)
        paper = dataclasses.replace(params, follower=FollowerParams(path_feedforward=False))
        report("no path feed-forward", path, paper, plant)
        literal_paper_follower(path, params, plant)
    print("== the paper's x controller")
    tune_figures(params, plant)


if __name__ == "__main__":
    main()
