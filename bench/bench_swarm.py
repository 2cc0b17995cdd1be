"""A swarm in one room, in lockstep: 10 drones with seeded random start/goal pairs in a 6 x 6 m
room with a few fixed and moving obstacles, each its own ground station, hearing the others
on the in-process bus (`groundstation fly --fast` on a `[[vehicles]]` scenario).

    python bench/bench_swarm.py [--seeds 20] [--first-seed 0] [--vehicles 10] [--json]

Per seed the room is flown twice: together (every vehicle solid, every state heard), and
alone (the same vehicles as ghosts that neither see, hit nor hear one another: each flies as
if it were alone in the room, with the same fixed and moving obstacles). Printed per seed and
over all: the share of vehicles that reached their goal, collisions between vehicles and with
obstacles (the emulator's truth; the goal is 0), the mean time to goal of those that reached
it together against the same vehicles alone, the least separation of two vehicles, and the
CPU per vehicle (process CPU seconds over the vehicles, per simulated second flown).

`--truth-fed` gives each ground station fixes from its vehicle's true pose instead of
reading the floor's tiles: the planning and traffic figures without the localization's cost
(most of a seed's time), so that 20 seeds fit in a sitting; the default reads the tiles.
`--sensor-fov 360` gives every vehicle an all-round range sensor (72 sectors) instead of the
emulator's front-facing 90 degrees: a box walking at a hovering drone from behind or the
side is seen only so.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import random
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from groundstation.errors import ConfigError
from groundstation.localization.fix import Fix
from groundstation.ports import JsonObject
from groundstation.runtime.fleet_flight import fly_fleet
from groundstation.runtime.flight_loop import Localize
from groundstation.runtime.memory_bus import MemoryBus
from groundstation.runtime.setup import load_setup
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.fleet_lockstep import LockstepFleet

ROOM_M = 6.0
WALL_KEEP_M = 0.5  # starts and goals this far from the walls
SPACING_M = 0.8  # starts (and goals) at least this far apart
FIXED = 3
MOVING = 2
PATTERN = """
[localization.pattern]      # the extended floor code over the 6 m room (docs/localization.md)
code = "extended"
tiles_x = 13
tiles_y = 13
cell_side_m = 0.03
cell_gap_m = 0.008
"""


def _point(rng: random.Random) -> tuple[float, float]:
    return (round(rng.uniform(WALL_KEEP_M, ROOM_M - WALL_KEEP_M), 2),
            round(rng.uniform(WALL_KEEP_M, ROOM_M - WALL_KEEP_M), 2))


def _spread(rng: random.Random, n: int, avoid: list[tuple[float, float, float]]
            ) -> list[tuple[float, float]]:
    """n points at least SPACING_M apart and outside the `avoid` discs (x, y, radius)."""
    points: list[tuple[float, float]] = []
    while len(points) < n:
        p = _point(rng)
        if all(abs(p[0] - q[0]) + abs(p[1] - q[1]) > SPACING_M * 1.2 for q in points) and all(
                (p[0] - x) ** 2 + (p[1] - y) ** 2 > r * r for x, y, r in avoid):
            points.append(p)
    return points


def scenario_text(seed: int, vehicles: int, *, ghosts: bool, fov_deg: float = 90.0) -> str:
    """The seed's room: fixed boxes, boxes walking loops, and the vehicles' missions, each
    with a range sensor of `fov_deg`."""
    rng = random.Random(seed)
    lines = [f'name = "swarm_{seed}{"_alone" if ghosts else ""}"',
             f"[room]\nx_min_m = 0.0\nx_max_m = {ROOM_M}\ny_min_m = 0.0\ny_max_m = {ROOM_M}",
             "[mission]\nstart = [0.5, 0.5]\ngoal = [5.5, 5.5]\naltitude_m = 1.2"]
    keep_out: list[tuple[float, float, float]] = []
    for _ in range(FIXED):
        x, y = rng.uniform(1.5, ROOM_M - 2.0), rng.uniform(1.5, ROOM_M - 2.0)
        lines.append(f"[[obstacles]]\nx_m = {x:.2f}\ny_m = {y:.2f}\nwidth_m = 0.4\n"
                     "depth_m = 0.4")
        keep_out.append((x + 0.2, y + 0.2, 0.9))
    for k in range(MOVING):
        a, b = _point(rng), _point(rng)
        lines.append(f"[[moving_obstacles]]\npath = [[{a[0]}, {a[1]}], [{b[0]}, {b[1]}]]\n"
                     f"width_m = 0.3\ndepth_m = 0.3\nspeed_mps = {0.2 + 0.1 * k:.1f}\n"
                     "loop = true\nstart_s = 5.0")
        keep_out += [(*a, 0.8)]
    starts = _spread(rng, vehicles, keep_out)
    goals = _spread(rng, vehicles, keep_out)
    for i, (start, goal) in enumerate(zip(starts, goals, strict=True)):
        lines.append(f'[[vehicles]]\nname = "d{i:02d}"\nstart = [{start[0]}, {start[1]}]\n'
                     f"goal = [{goal[0]}, {goal[1]}]" + ("\nsolid = false" if ghosts else ""))
    sensor = (f"[sim.range_sensor]\nfov_deg = {fov_deg}\n"
              f"sectors = {max(1, min(72, round(18 * fov_deg / 90.0)))}\n")
    return "\n\n".join(lines) + "\n" + PATTERN + "\n" + sensor


class Deaf(MemoryBus):
    """Nobody hears anybody: each ground station flies as if alone."""

    def publish(self, key: str, payload: JsonObject) -> None:
        del key, payload


def _truth_fed(fleet: LockstepFleet) -> Callable[[str], Localize]:
    """Each vehicle's fixes from its true pose, whatever the frame shows (it is not read,
    so not rendered either)."""
    drones = dict(zip(fleet.links, fleet.fleet.drones, strict=True))  # in `[[vehicles]]` order

    def localize_for(name: str) -> Localize:
        def truth(frame: object, telemetry: object) -> Fix:
            del frame, telemetry
            pose = drones[name].pose
            return Fix(pose.x_m, pose.y_m, pose.yaw_rad, pose.z_m, 1.0, ((0, 0),))
        return truth
    return localize_for


async def _fly(path: Path, *, alone: bool, truth_fed: bool) -> dict[str, Any]:
    setup = load_setup(path)
    began = time.process_time()
    async with LockstepFleet(setup.scenario, sim_config_from_scenario(setup.scenario)) as fleet:
        bus = Deaf(fleet.clock.now_s) if alone else None
        flights = await fly_fleet(setup, fleet, bus=bus,
                                  localize_for=_truth_fed(fleet) if truth_fed else None)
    cpu_s = time.process_time() - began
    score = fleet.score()
    return {"arrived": {f.name: f.arrived_t_s for f in flights if f.core.reached},
            "vehicles": len(flights), "score": score,
            "cpu_per_vehicle": cpu_s / len(flights) / max(score["sim_time_s"], 1e-9)}


def one_seed(seed: int, vehicles: int, *, truth_fed: bool, fov_deg: float = 90.0
             ) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as folder:
        runs = {}
        for alone in (False, True):
            path = Path(folder) / f"swarm_{seed}_{alone}.toml"
            path.write_text(scenario_text(seed, vehicles, ghosts=alone, fov_deg=fov_deg))
            runs[alone] = asyncio.run(_fly(path, alone=alone, truth_fed=truth_fed))
    together, alone_run = runs[False], runs[True]
    both = [n for n in together["arrived"] if n in alone_run["arrived"]]
    score = together["score"]
    return {
        "seed": seed,
        "reached": len(together["arrived"]) / together["vehicles"],
        "reached_alone": len(alone_run["arrived"]) / alone_run["vehicles"],
        "vehicle_collisions": score["vehicle_collisions"],
        "obstacle_collisions": score["obstacle_collisions"],
        "min_separation_m": score["min_vehicle_separation_m"],
        "time_to_goal_s": statistics.fmean(together["arrived"][n] for n in both) if both
        else None,
        "time_to_goal_alone_s": statistics.fmean(alone_run["arrived"][n] for n in both)
        if both else None,
        "cpu_per_vehicle": together["cpu_per_vehicle"],
    }


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--vehicles", type=int, default=10)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--truth-fed", action="store_true",
                        help="fixes from the true poses instead of the tiles (see above)")
    parser.add_argument("--sensor-fov", type=float, default=90.0, metavar="DEG",
                        help="every vehicle's range sensor's field of view (see above)")
    args = parser.parse_args()
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        try:
            row = one_seed(seed, args.vehicles, truth_fed=args.truth_fed,
                           fov_deg=args.sensor_fov)
        except ConfigError as exc:  # a drawn room the scenario checks refuse
            print(f"seed {seed}: skipped ({exc})", file=sys.stderr)
            continue
        rows.append(row)
        if not args.json:
            print(f"seed {seed:3d}: reached {row['reached']:.0%} (alone "
                  f"{row['reached_alone']:.0%}), collisions {row['vehicle_collisions']} "
                  f"vehicle / {row['obstacle_collisions']} obstacle, min separation "
                  f"{_fmt(row['min_separation_m'], '.2f')} m, time to goal "
                  f"{_fmt(row['time_to_goal_s'], '.1f')} s (alone "
                  f"{_fmt(row['time_to_goal_alone_s'], '.1f')} s), CPU per vehicle "
                  f"{row['cpu_per_vehicle']:.1%} of a core per simulated second", flush=True)
    timed = [r for r in rows if r["time_to_goal_s"] is not None]
    total = {
        "seeds": len(rows), "vehicles": args.vehicles,
        "reached": statistics.fmean(r["reached"] for r in rows) if rows else None,
        "vehicle_collisions": sum(r["vehicle_collisions"] for r in rows),
        "obstacle_collisions": sum(r["obstacle_collisions"] for r in rows),
        "time_to_goal_s": statistics.fmean(r["time_to_goal_s"] for r in timed) if timed
        else None,
        "time_to_goal_alone_s": statistics.fmean(r["time_to_goal_alone_s"] for r in timed)
        if timed else None,
        "cpu_per_vehicle": statistics.fmean(r["cpu_per_vehicle"] for r in rows) if rows
        else None,
    }
    if args.json:
        print(json.dumps({"seeds": rows, "total": total}))
    else:
        print(f"all: {total['seeds']} seeds x {total['vehicles']} vehicles, reached "
              f"{_fmt(total['reached'], '.1%')}, collisions {total['vehicle_collisions']} "
              f"vehicle / {total['obstacle_collisions']} obstacle, mean time to goal "
              f"{_fmt(total['time_to_goal_s'], '.1f')} s together against "
              f"{_fmt(total['time_to_goal_alone_s'], '.1f')} s alone, CPU per vehicle "
              f"{_fmt(total['cpu_per_vehicle'], '.1%')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
