"""The JSON payloads on the zenoh bus: key names, builders for what the ground station
publishes (the `state` from the flight core's tick snapshot, `state_report`), and the
validation of the commands it accepts. Pure: no zenoh, no clock.

Every object carries `"schema": "groundstation.<name>/<version>"`. The version is bumped only
for a change that breaks a reader (a field removed, renamed or re-meant); new fields may
appear without a bump, so readers ignore fields they do not know. Commands are strict the
other way round: an unknown field is refused, so a typo never moves the drone. Numbers that
are not finite are published as null. docs/zenoh-schema.md documents every field.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from groundstation.errors import InputError
from groundstation.flight.events import EventKind
from groundstation.ports import JsonObject
from groundstation.types import (
    OperatorAbort,
    OperatorCommand,
    OperatorGoal,
    OperatorKill,
    OperatorLand,
)

if TYPE_CHECKING:  # types only: building payloads loads neither the flight core nor numpy
    from groundstation.flight.moving import MovingObstacle
    from groundstation.flight.tick_io import TickSnapshot
    from groundstation.localization.fix import Fix as FixLike
    from groundstation.planning.geometry import BoxLike

KEY_ROOT = "groundstation"
STATE = "groundstation.state/1"
PATH = "groundstation.path/1"
OBSTACLES = "groundstation.obstacles/1"
MOVING = "groundstation.moving/1"
EVENT = "groundstation.event/1"
REPLY = "groundstation.cmd_reply/1"
CAMERA = "groundstation.camera/1"
COMMAND_SCHEMAS = {
    "goal": "groundstation.cmd.goal/1",
    "land": "groundstation.cmd.land/1",
    "abort": "groundstation.cmd.abort/1",
    "kill": "groundstation.cmd.kill/1",
}

Topic = Literal["state", "path", "obstacles", "moving", "events", "camera"]
CommandKind = Literal["goal", "land", "abort", "kill"]
COMMAND_KINDS: tuple[CommandKind, ...] = ("goal", "land", "abort", "kill")
KILL_CONFIRMATION = "kill"  # `"confirm": "kill"`: stopping the motors in the air is never a typo

MAX_COMMAND_BYTES = 4096
MAX_JSON_DEPTH = 4  # a command is an object holding `auth`: two levels; nothing needs more
MAX_REQUEST_ID_CHARS = 64
VEHICLE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


def check_vehicle_name(vehicle: str) -> str:
    """A vehicle name is one key chunk: letters, digits, `_ . -`, at most 64 characters."""
    if not VEHICLE_NAME.fullmatch(vehicle):
        raise InputError(f"vehicle name {vehicle!r}: use 1 to 64 letters, digits, '_', '.' "
                         "or '-', starting with a letter or digit")
    return vehicle


def topic_key(vehicle: str, topic: Topic) -> str:
    """`groundstation/<vehicle>/<topic>`."""
    return f"{KEY_ROOT}/{check_vehicle_name(vehicle)}/{topic}"


def command_key(vehicle: str, kind: CommandKind) -> str:
    """`groundstation/<vehicle>/cmd/<kind>`."""
    return f"{KEY_ROOT}/{check_vehicle_name(vehicle)}/cmd/{kind}"


ALL_STATES = f"{KEY_ROOT}/*/state"
"""Subscribe here to hear every vehicle's state."""
ALL_PATHS = f"{KEY_ROOT}/*/path"


# One encoder for every payload (json.dumps would build one a call); payloads hold no cycles.
_to_json = json.JSONEncoder(allow_nan=False, separators=(",", ":"), check_circular=False).encode


def to_json(payload: JsonObject) -> bytes:
    """Compact UTF-8 JSON; raises ValueError for a NaN or Inf that slipped past a builder."""
    return _to_json(payload).encode()


def _num(value: float | None, digits: int = 4) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return round(float(value), digits)


@dataclass(frozen=True, slots=True)
class TickFigures:
    """The control loop's own figures, over the flight so far."""

    count: int
    overruns: int
    compute_ms_p50: float
    compute_ms_p99: float
    latency_ms_p99: float | None  # frame capture to command sent; None before the first


@dataclass(frozen=True, slots=True)
class StateReport:
    """One `state` message: the estimate in the room frame and how the flight goes."""

    vehicle: str
    time_s: float  # seconds since the flight started (the runtime's monotonic clock)
    unix_time_s: float
    phase: str
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    vx_mps: float  # room frame
    vy_mps: float
    vz_mps: float
    sigma_m: float  # 1-sigma position uncertainty of the estimate
    fix_age_s: float  # age of the newest tile fix used
    fresh: bool  # the estimate has a recent fix
    battery_pct: float | None
    path_error_m: float | None  # distance from the designed path; None without a path
    distance_to_goal_m: float | None
    goal: tuple[float, float] | None
    link_connected: bool
    tick: TickFigures
    body_radius_m: float | None = None  # the disc the others keep clear of; None: not said


def state_report(tick: TickSnapshot, *, vehicle: str, unix_time_s: float, link_connected: bool,
                 figures: TickFigures, body_radius_m: float | None = None) -> StateReport:
    """The `state` message of one tick of the flight core; `body_radius_m` is the
    follower's, so other vehicles know how much room this one takes."""
    estimate, sample, goal = tick.estimate, tick.telemetry, tick.goal
    nan = math.nan
    x, y = (estimate.x_m, estimate.y_m) if estimate is not None else (nan, nan)
    return StateReport(
        vehicle=vehicle,
        time_s=tick.t_s,
        unix_time_s=unix_time_s,
        phase=tick.phase.value,
        x_m=x, y_m=y,
        z_m=sample.altitude_m if sample is not None else nan,
        yaw_rad=estimate.yaw_rad if estimate is not None else nan,
        vx_mps=estimate.vx_mps if estimate is not None else nan,
        vy_mps=estimate.vy_mps if estimate is not None else nan,
        vz_mps=sample.vz_mps if sample is not None else nan,
        sigma_m=estimate.sigma_m if estimate is not None else nan,
        fix_age_s=estimate.fix_age_s if estimate is not None else nan,
        fresh=estimate.fresh if estimate is not None else False,
        battery_pct=sample.battery_pct if sample is not None else None,
        path_error_m=tick.path_error_m,
        distance_to_goal_m=math.hypot(x - goal[0], y - goal[1]),
        goal=goal,
        link_connected=link_connected,
        tick=figures,
        body_radius_m=body_radius_m,
    )


def state_payload(report: StateReport) -> dict[str, object]:
    r = report
    return {
        "schema": STATE,
        "vehicle": r.vehicle,
        "time_s": _num(r.time_s, 3),
        "unix_time_s": _num(r.unix_time_s, 3),
        "phase": r.phase,
        "pose": {"x_m": _num(r.x_m), "y_m": _num(r.y_m), "z_m": _num(r.z_m),
                 "yaw_rad": _num(r.yaw_rad)},
        "velocity": {"vx_mps": _num(r.vx_mps), "vy_mps": _num(r.vy_mps),
                     "vz_mps": _num(r.vz_mps)},
        "estimate": {"sigma_m": _num(r.sigma_m), "fix_age_s": _num(r.fix_age_s, 3),
                     "fresh": r.fresh},
        "battery_pct": _num(r.battery_pct, 1),
        "body_radius_m": _num(r.body_radius_m),
        "path": {"error_m": _num(r.path_error_m), "distance_to_goal_m": _num(r.distance_to_goal_m),
                 "goal": None if r.goal is None else _point(r.goal)},
        "link": {"connected": r.link_connected},
        "tick": {"count": r.tick.count, "overruns": r.tick.overruns,
                 "compute_ms_p50": _num(r.tick.compute_ms_p50, 3),
                 "compute_ms_p99": _num(r.tick.compute_ms_p99, 3),
                 "latency_ms_p99": _num(r.tick.latency_ms_p99, 3)},
    }


def _point(xy: tuple[float, float]) -> dict[str, float | None]:
    return {"x_m": _num(xy[0]), "y_m": _num(xy[1])}


def path_payload(*, vehicle: str, time_s: float, revision: int, reason: str,
                 waypoints: Sequence[tuple[float, float]], goal: tuple[float, float] | None,
                 ) -> dict[str, object]:
    """The designed path, published when it changes; `revision` counts the paths."""
    return {"schema": PATH, "vehicle": vehicle, "time_s": _num(time_s, 3),
            "revision": revision, "reason": reason,
            "waypoints": [[_num(x), _num(y)] for x, y in waypoints],
            "goal": None if goal is None else _point(goal)}


def obstacles_payload(*, vehicle: str, time_s: float, revision: int, inflation_m: float,
                      known: Sequence[BoxLike], sensed: Sequence[BoxLike]) -> dict[str, object]:
    """The obstacle map, published when it changes: known from the scenario, sensed in flight."""

    def rects(items: Sequence[BoxLike]) -> list[dict[str, float | None]]:
        return [{"x_m": _num(r.x_m), "y_m": _num(r.y_m), "width_m": _num(r.width_m),
                 "depth_m": _num(r.depth_m)} for r in items]

    return {"schema": OBSTACLES, "vehicle": vehicle, "time_s": _num(time_s, 3),
            "revision": revision, "inflation_m": _num(inflation_m), "known": rects(known),
            "sensed": rects(sensed)}


Predicted = tuple[float, float, float, float]
"""One point of a prediction: (seconds after the message's `time_s`, x_m, y_m, radius_m of the
disc the planner keeps clear of then: the object's own radius grown by its uncertainty, not
by this vehicle's body and margin)."""


def moving_payload(*, vehicle: str, time_s: float, now_s: float,
                   tracked: Sequence[tuple[MovingObstacle, Sequence[Predicted]]],
                   ) -> dict[str, object]:
    """What the flight core tracks that moves (other vehicles, range objects), each with its
    predicted track; `time_s` since the flight started, as in `state`, and `now_s` the same
    moment on the core's clock, which `MovingObstacle.seen_s` is stamped on (for the ages)."""
    return {"schema": MOVING, "vehicle": vehicle, "time_s": _num(time_s, 3), "objects": [
        {"key": o.key, "kind": o.key.partition(":")[0], "x_m": _num(o.x_m), "y_m": _num(o.y_m),
         "vx_mps": _num(o.vx_mps), "vy_mps": _num(o.vy_mps), "radius_m": _num(o.radius_m),
         "sigma_m": _num(o.sigma_m), "age_s": _num(now_s - o.seen_s, 3),
         "intent": [[_num(x), _num(y)] for x, y in o.intent],
         "prediction": [{"ahead_s": _num(ahead_s, 3), "x_m": _num(x), "y_m": _num(y),
                         "radius_m": _num(radius)} for ahead_s, x, y, radius in points]}
        for o, points in tracked]}


def event_payload(*, vehicle: str, time_s: float, unix_time_s: float, kind: EventKind,
                  message: str, details: JsonObject | None = None) -> dict[str, object]:
    """One thing that happened: a phase change, a re-plan, a failsafe, a command, the link."""
    return {"schema": EVENT, "vehicle": vehicle, "time_s": _num(time_s, 3),
            "unix_time_s": _num(unix_time_s, 3), "kind": kind, "message": message,
            "details": dict(details or {})}


def camera_payload(*, vehicle: str, time_s: float, unix_time_s: float, sequence: int,
                   width_px: int, height_px: int, jpeg_base64: str, fix: FixLike | None,
                   tiles: Sequence[tuple[tuple[int, int], Sequence[tuple[float, float]], bool]],
                   ) -> dict[str, object]:
    """A bottom-camera frame as JPEG (base64), the fix read from it and the outlines of the
    tiles in it, in the image's pixels (u right, v down), each with whether the fix read it,
    at `camera_rate_hz`."""
    return {"schema": CAMERA, "vehicle": vehicle, "time_s": _num(time_s, 3),
            "unix_time_s": _num(unix_time_s, 3), "sequence": sequence,
            "width_px": width_px, "height_px": height_px, "format": "jpeg",
            "jpeg_base64": jpeg_base64,
            "fix": None if fix is None else {
                "x_m": _num(fix.x_m), "y_m": _num(fix.y_m), "yaw_rad": _num(fix.yaw_rad),
                "altitude_m": _num(fix.altitude_m), "quality": _num(fix.quality, 3),
                "tile": list(fix.tile), "tiles_seen": fix.tiles_seen},
            "tiles": [{"code": list(code), "corners_px": [[_num(u, 1), _num(v, 1)]
                                                          for u, v in corners],
                       "read": read}
                      for code, corners, read in tiles]}


def reply_payload(*, vehicle: str, command: CommandKind, accepted: bool, reason: str = "",
                  request_id: str = "") -> dict[str, object]:
    """The answer to a command query."""
    return {"schema": REPLY, "vehicle": vehicle, "command": command, "accepted": accepted,
            "reason": reason, "request_id": request_id}


@dataclass(frozen=True, slots=True)
class Rejection:
    """Why a command was refused (sent back in the reply)."""

    reason: str
    request_id: str = ""


_FIELDS: dict[CommandKind, frozenset[str]] = {
    "goal": frozenset({"schema", "x_m", "y_m", "request_id", "auth"}),
    "land": frozenset({"schema", "request_id", "auth"}),
    "abort": frozenset({"schema", "request_id", "auth"}),
    "kill": frozenset({"schema", "confirm", "request_id", "auth"}),
}


def _no_constants(name: str) -> object:
    raise ValueError(f"{name} is not allowed")


def _nesting_depth_over(text: str, limit: int) -> bool:
    """True when brackets outside strings nest deeper than `limit` (a linear scan, so the
    JSON parser never recurses on a hostile payload)."""
    if text.count("[") + text.count("{") <= limit:  # the usual command: no scan needed
        return False
    depth, in_string, escaped = 0, False, False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            if depth > limit:
                return True
        elif char in "]}":
            depth -= 1
    return False


def decode_object(payload: bytes, *, max_bytes: int, max_depth: int) -> dict[str, object] | str:
    """`payload` as a JSON object, or what is wrong with it; size and nesting depth are
    checked before parsing, and NaN or Infinity tokens are refused."""
    if len(payload) > max_bytes:
        return f"payload of {len(payload)} bytes (at most {max_bytes})"
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError:
        return "payload is not UTF-8 text"
    if _nesting_depth_over(text, max_depth):
        return f"payload nests deeper than {max_depth} levels"
    try:
        data = json.loads(text, parse_constant=_no_constants)
    except ValueError as exc:  # JSONDecodeError is a ValueError
        return f"payload is not JSON: {exc}"
    if not isinstance(data, dict):
        return f"payload must be a JSON object, got {type(data).__name__}"
    return data


def decode_command(payload: bytes | None) -> dict[str, object] | Rejection:
    """A command query's payload as a JSON object (`{}` for none)."""
    if not payload:
        return {}
    data = decode_object(payload, max_bytes=MAX_COMMAND_BYTES, max_depth=MAX_JSON_DEPTH)
    return Rejection(data) if isinstance(data, str) else data


def parse_command(kind: CommandKind, vehicle: str, payload: bytes | None,
                  ) -> OperatorCommand | Rejection:
    """Validate one command query's payload: `decode_command`, then `command_from`."""
    data = decode_command(payload)
    return data if isinstance(data, Rejection) else command_from(kind, vehicle, data)


def command_from(kind: CommandKind, vehicle: str, data: JsonObject,
                 ) -> OperatorCommand | Rejection:
    """The command in a decoded payload (its `auth` already checked by the bus).

    `land` and `abort` may come as `{}` (no payload, when no credential is required);
    `goal` needs `{"schema": "groundstation.cmd.goal/1", "x_m": ..., "y_m": ...}` and
    `kill` `{"schema": "groundstation.cmd.kill/1", "confirm": "kill"}`.
    """
    if not set(data) - {"auth"}:
        if kind == "goal":
            return Rejection(f"a goal needs a payload: {{\"schema\": "
                             f"\"{COMMAND_SCHEMAS['goal']}\", \"x_m\": ..., \"y_m\": ...}}")
        if kind == "land":
            return OperatorLand(vehicle)
        if kind == "abort":
            return OperatorAbort(vehicle)
    request_id = data.get("request_id", "")
    if not isinstance(request_id, str) or len(request_id) > MAX_REQUEST_ID_CHARS:
        return Rejection(f"'request_id' must be a string of at most {MAX_REQUEST_ID_CHARS} "
                         "characters")
    expected = COMMAND_SCHEMAS[kind]
    if data.get("schema") != expected:
        return Rejection(f"'schema' must be {expected!r}, got {data.get('schema')!r}",
                         request_id)
    unknown = sorted(set(data) - _FIELDS[kind])
    if unknown:
        return Rejection(f"unknown field(s) {', '.join(map(repr, unknown))} (allowed: "
                         f"{', '.join(sorted(_FIELDS[kind]))})", request_id)
    if kind == "land":
        return OperatorLand(vehicle, request_id)
    if kind == "abort":
        return OperatorAbort(vehicle, request_id)
    if kind == "kill":
        if data.get("confirm") != KILL_CONFIRMATION:
            return Rejection(f"a kill stops the motors in the air: confirm it with "
                             f"\"confirm\": \"{KILL_CONFIRMATION}\" (cmd/abort holds, then "
                             "lands)", request_id)
        return OperatorKill(vehicle, request_id)
    coordinates: list[float] = []
    for name in ("x_m", "y_m"):
        value = data.get(name)
        if value is None:
            return Rejection(f"missing field {name!r} (metres, room frame)", request_id)
        if isinstance(value, bool) or not isinstance(value, int | float):
            return Rejection(f"{name!r} must be a number, got {json.dumps(value)}", request_id)
        number = float(value) if abs(value) < 1e300 else math.inf  # 1e400 parses as inf
        if not math.isfinite(number):
            return Rejection(f"{name!r} must be a finite number", request_id)
        coordinates.append(number)
    return OperatorGoal(vehicle, coordinates[0], coordinates[1], request_id)
