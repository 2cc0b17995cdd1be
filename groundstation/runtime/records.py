"""The records of the flight log, each built in one place: the tick record from the flight
core's `TickOutput` (`tick_record`), the header's scenario snapshot, paths, obstacles, events
and the emulator's truth.

Every record is a JSON object with `kind` and `t_s` (seconds since the flight started on the
runtime's clock); `FlightLogWriter` writes them one per line. The header carries a snapshot
of the scenario (room, obstacles, mission, planner) and, from `groundstation fly`, the floor's
tile pattern (`floor`), so `groundstation replay` redraws a flight, and plays it into the
live page on its own tile grid, without the scenario or the config file. A tick's `moving`
lists the peers and range tracks the planner avoided then (`flight.moving.MovingObstacle`,
seen at `seen_t_s`), a truth record's `sim_t_s` is its emulator time (where the scenario's
moving obstacles were then).

| kind | written | fields |
| --- | --- | --- |
| `header` | first | `schema`, `vehicle`, `scenario`, `floor`, `tick_rate_hz`, `link`, `tlog`, ... |
| `tick` | every control tick | inputs, estimate, plan revision, follower, command, `moving` |
| `path` | when the designed path changes | `revision`, `reason`, `waypoints`, `goal`, `plan_ms` |
| `obstacles` | when the sensed obstacles change | `revision`, `sensed` boxes |
| `event` | phases, re-plans, failsafes, commands, link | `event` (kind), `message`, `details` |
| `end` | when the loop stops | `outcome`, `reached`, counters |
| `truth` | after the flight, emulator only | `t_s`, `x_m`, `y_m`, `z_m`, `yaw_rad`, `sim_t_s` |
| `truth_score` | after the flight, emulator only | `collisions`, `collided_with`, ... |
| `summary` | last | the flight summary (`groundstation.runtime.summary`) |
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Protocol

from groundstation.errors import InputError
from groundstation.flight.events import FlightEvent
from groundstation.flight.navigator import DesignedPath
from groundstation.flight.tick_io import ObstacleUpdate, TickOutput
from groundstation.localization.pattern import FloorPattern
from groundstation.planning.geometry import BoxLike
from groundstation.planning.params import PlannerParams
from groundstation.runtime.flight_log import RING_S
from groundstation.scenario import Mission, Obstacle, Room, Scenario, Sensing

LOG_SCHEMA = "groundstation.flight_log/1"


def scenario_snapshot(scenario: Scenario) -> dict[str, Any]:
    """The parts of a scenario a flight plot and summary need, as JSON."""
    return {
        "name": scenario.name,
        "source": str(scenario.source),
        "room": dataclasses.asdict(scenario.room),
        "mission": {"start": list(scenario.mission.start), "goal": list(scenario.mission.goal),
                    "altitude_m": scenario.mission.altitude_m},
        "sensing": dataclasses.asdict(scenario.sensing),
        "obstacles": [dataclasses.asdict(o) for o in scenario.obstacles],
        "moving_obstacles": [dataclasses.asdict(m) for m in scenario.moving_obstacles],
        "planner": dataclasses.asdict(scenario.planner),
    }


def scenario_from_snapshot(snapshot: Mapping[str, Any], where: str) -> Scenario:
    """The scenario of a header's snapshot; a malformed one is an InputError naming `where`."""
    try:
        mission = snapshot["mission"]
        return Scenario(
            name=str(snapshot["name"]),
            room=Room(**snapshot["room"]),
            mission=Mission(tuple(mission["start"]), tuple(mission["goal"]),
                            mission["altitude_m"]),
            sensing=Sensing(**snapshot["sensing"]),
            obstacles=tuple(Obstacle(**o) for o in snapshot["obstacles"]),
            planner=PlannerParams(**snapshot["planner"]),
            source=str(snapshot.get("source", where)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{where}: the header's scenario is not usable: {exc}") from None


def floor_snapshot(floor: FloorPattern) -> dict[str, Any]:
    """The floor's tile pattern as the header keeps it (`floor`)."""
    return dataclasses.asdict(floor)


def floor_from_header(header: Mapping[str, Any], where: str) -> FloorPattern | None:
    """The header's floor (None: a log written without one); a malformed one is an
    InputError naming `where`."""
    snapshot = header.get("floor")
    if snapshot is None:
        return None
    try:
        return FloorPattern(**snapshot)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}: the header's floor is not usable: {exc}") from None


def boxes(items: Sequence[BoxLike]) -> list[dict[str, float]]:
    return [{"x_m": b.x_m, "y_m": b.y_m, "width_m": b.width_m, "depth_m": b.depth_m}
            for b in items]


def path_record(path: DesignedPath) -> dict[str, Any]:
    return {"kind": "path", "t_s": path.time_s, "revision": path.revision,
            "reason": path.reason, "waypoints": [list(p) for p in path.waypoints],
            "goal": list(path.goal), "plan_ms": path.plan_ms}


def obstacles_record(t_s: float, obstacles: ObstacleUpdate) -> dict[str, Any]:
    return {"kind": "obstacles", "t_s": t_s, "revision": obstacles.revision,
            "sensed": boxes(obstacles.sensed)}


def tick_record(out: TickOutput) -> dict[str, Any]:
    """One tick as the flight log keeps it (the runtime adds its `timing`)."""
    tick = out.snapshot
    now, start = tick.now_s, tick.start_s
    sample, estimate, status, command = tick.telemetry, tick.estimate, tick.follower, out.command
    return {
        "kind": "tick",
        "t_s": tick.t_s,
        "phase": tick.phase.value,
        "action": tick.verdict.action.name.lower(),
        "reasons": list(tick.verdict.reasons),
        "telemetry": None if sample is None else {
            "age_s": now - sample.time_s, "altitude_m": sample.altitude_m,
            "roll_rad": sample.roll_rad, "pitch_rad": sample.pitch_rad,
            "yaw_rad": sample.yaw_rad, "vx_body_mps": sample.vx_body_mps,
            "vy_body_mps": sample.vy_body_mps, "vz_mps": sample.vz_mps,
            "battery_pct": sample.battery_pct, "flight_state": sample.flight_state.value,
            "samples": tick.telemetry_samples},
        "fixes": [None if r.fix is None else {
            "capture_t_s": r.capture_time_s - start, "x_m": r.fix.x_m,
            "y_m": r.fix.y_m, "yaw_rad": r.fix.yaw_rad, "quality": r.fix.quality,
            "tiles": r.fix.tiles_seen, "compute_ms": r.compute_ms} for r in tick.fixes],
        "ranges": tick.ranges,
        "estimate": None if estimate is None else {
            "x_m": estimate.x_m, "y_m": estimate.y_m, "yaw_rad": estimate.yaw_rad,
            "vx_mps": estimate.vx_mps, "vy_mps": estimate.vy_mps,
            "sigma_m": estimate.sigma_m, "fix_age_s": estimate.fix_age_s,
            "fresh": estimate.fresh},
        "path_revision": tick.path.revision if tick.path is not None else 0,
        "goal": list(tick.goal),
        "follower": None if status is None else {
            "path_error_m": status.path_error_m, "progress": status.progress,
            "distance_to_goal_m": status.distance_to_goal_m,
            "reference_xy_m": list(status.reference_xy_m), "arrived": status.arrived},
        "command": None if command is None else [command.forward, command.left, command.up,
                                                 command.yaw_ccw],
        "request": out.request,
        "moving": [{"key": m.key, "x_m": m.x_m, "y_m": m.y_m, "vx_mps": m.vx_mps,
                    "vy_mps": m.vy_mps, "radius_m": m.radius_m, "sigma_m": m.sigma_m,
                    "seen_t_s": m.seen_s - start} for m in (t.obstacle for t in tick.moving)],
    }


class TruePose(Protocol):
    """One point of an emulator's true trajectory (sim_bridge's `TrajectoryPoint`)."""

    @property
    def t_s(self) -> float: ...
    @property
    def x_m(self) -> float: ...
    @property
    def y_m(self) -> float: ...
    @property
    def z_m(self) -> float: ...
    @property
    def yaw_rad(self) -> float: ...


TRUTH_SCORE_KEYS = ("collisions", "collided_with", "min_clearance_m", "reached_goal",
                    "distance_flown_m", "max_speed_mps", "flight_time_s", "seed", "failsafes")


def truth_records(points: Iterable[TruePose], flight_time_s: Callable[[float], float],
                  score: Mapping[str, Any], score_time_s: float) -> list[dict[str, Any]]:
    """The emulator's true trajectory from the flight's start on, then its score;
    `flight_time_s` maps emulator time to seconds since the flight started."""
    records = [{"kind": "truth", "t_s": t, "x_m": p.x_m, "y_m": p.y_m, "z_m": p.z_m,
                "yaw_rad": p.yaw_rad, "sim_t_s": p.t_s}  # where the moving boxes were then
               for p in points if (t := flight_time_s(p.t_s)) >= 0.0]
    records.append({"kind": "truth_score", "t_s": flight_time_s(score_time_s),
                    **{k: score[k] for k in TRUTH_SCORE_KEYS}})
    return records


def log_failure_event(time_s: float, failure: str) -> FlightEvent:
    """The one event saying the flight log stopped writing to disk (reliability plan, R15)."""
    return FlightEvent(time_s, "failsafe", f"flight log: writing failed ({failure}): from "
                       f"here on only the last {RING_S:g} s are kept, written at the end",
                       {"failure": failure})


def event_record(event: FlightEvent) -> dict[str, Any]:
    return {"kind": "event", "t_s": event.time_s, "event": event.kind,
            "message": event.message, "details": dict(event.details)}
