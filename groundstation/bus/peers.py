"""Other vehicles heard on the bus: their `state` and `path` checked before the flight core
sees them (issue 16). Pure: no zenoh, no clock of its own.

`PeerParser` turns one vehicle's payloads into `PeerObservation`s, or a one-line rejection
naming the peer and the field: a pose or velocity that is missing or not finite (`null` on
the bus), a pose outside the room by more than `ROOM_MARGIN_M`, a speed no indoor vehicle
flies (`MAX_PEER_SPEED_MPS`), or a jump from its last accepted state that this speed does not
explain in the time between them (a teleport). The last accepted state stays the reference,
so a peer that really did move (a re-localised estimate) is accepted again once enough time
has passed to explain it. Its latest `path` becomes the observation's intent: the waypoints
still ahead of it. A peer that falls silent is never forgotten here: the flight core ages
its last observation.

`PeerMailbox` is the `PeerInbox` port over raw payloads: the bus hands it each sample from
its own threads (`offer`), the flight loop takes what arrived (`poll`), never blocking.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import threading
from collections import deque
from collections.abc import Callable, Mapping

from groundstation.bus import schema
from groundstation.flight.moving import PeerObservation
from groundstation.planning.geometry import Point, RoomLike

ROOM_MARGIN_M = 0.5  # an estimate near a wall may stray past it by its noise, not by more
MAX_PEER_SPEED_MPS = 3.0  # indoors, beyond any of the project's vehicles: a bad estimate
JUMP_SLACK_M = 0.3  # a jump within this (plus 3 sigma of each estimate) is noise
DEFAULT_BODY_RADIUS_M = 0.25  # a peer that does not say: a bit larger than ours (0.2 m)
MAX_BODY_RADIUS_M = 1.5
DEFAULT_SIGMA_M = 0.1  # a peer that does not publish `estimate.sigma_m`
MAX_WAYPOINTS = 512
MAX_PEER_BYTES = 64 * 1024  # a path of MAX_WAYPOINTS fits with room to spare
MAX_PEER_DEPTH = 4  # state: payload > pose; path: payload > waypoints > point
MAX_PEERS = 64  # vehicles one mailbox keeps apart: a flood of names cannot grow it
MAX_WAITING_REJECTIONS = 64


@dataclasses.dataclass(frozen=True, slots=True)
class _Accepted:
    """The reference the next state of the same peer is checked against."""

    peer_time_s: float
    received_s: float
    x_m: float
    y_m: float
    sigma_m: float


# Fields a peer may leave out or leave `null` (unknown: another program, an older ground
# station, a replay); the others must be finite numbers.
_DEFAULTS = {"estimate.sigma_m": DEFAULT_SIGMA_M, "body_radius_m": DEFAULT_BODY_RADIUS_M}


def _finite(payload: Mapping[str, object], dotted: str, default: float | None) -> float | str:
    """The number at `dotted` (e.g. "pose.x_m"), `default` when absent or null (for a field
    that has one), or what is wrong with it."""
    value: object = payload
    for part in dotted.split("."):
        if not isinstance(value, Mapping) or part not in value:
            if default is not None:
                return default
            return f"{dotted} is missing: a finite number needed"
        value = value[part]
    if value is None and default is not None:
        return default
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return f"{dotted} is {'null' if value is None else repr(value)}: a finite number needed"
    return float(value)


GROUND_PHASES = ("checks", "landed")  # a peer's phases before take-off and after landing


def _no_pose(payload: Mapping[str, object]) -> bool:
    """The state says its estimate is unknown: a `pose` whose x and y are null."""
    pose = payload.get("pose")
    return isinstance(pose, Mapping) and pose.get("x_m") is None and pose.get("y_m") is None


class PeerParser:
    """Checks the payloads of every vehicle but `own_vehicle` in `room`. Not thread-safe:
    one caller at a time (`PeerMailbox` holds a lock around it)."""

    def __init__(self, own_vehicle: str, room: RoomLike) -> None:
        self.own_vehicle = own_vehicle
        self._room = room
        self._accepted: dict[str, _Accepted] = {}
        self._paths: dict[str, tuple[Point, ...]] = {}

    def state(self, payload: Mapping[str, object], received_s: float,
              ) -> PeerObservation | str | None:
        """One `groundstation.state/1` payload, received at `received_s` (any clock that only
        goes forward: it times the jump when the peer's own `time_s` does not advance); None
        for a peer on the ground that has no pose yet (nothing to avoid, nothing wrong)."""
        name, problem = self._vehicle(payload, schema.STATE, "state")
        if problem is not None:
            return problem
        if payload.get("phase") in GROUND_PHASES and _no_pose(payload):
            return None
        numbers: dict[str, float] = {}
        for dotted in ("time_s", "pose.x_m", "pose.y_m", "velocity.vx_mps", "velocity.vy_mps",
                       "estimate.sigma_m", "body_radius_m"):
            value = _finite(payload, dotted, _DEFAULTS.get(dotted))
            if isinstance(value, str):
                return f"peer {name!r} state: {value}"
            numbers[dotted] = value
        phase = payload.get("phase")
        x, y = numbers["pose.x_m"], numbers["pose.y_m"]
        vx, vy = numbers["velocity.vx_mps"], numbers["velocity.vy_mps"]
        sigma, radius = numbers["estimate.sigma_m"], numbers["body_radius_m"]
        problem = ("phase is not a string" if not isinstance(phase, str)
                   else self._implausible(name, numbers["time_s"], received_s, x, y, vx, vy,
                                          sigma, radius))
        if problem is not None:
            return f"peer {name!r} state: {problem}"
        assert isinstance(phase, str)
        self._accepted[name] = _Accepted(numbers["time_s"], received_s, x, y, sigma)
        return PeerObservation(vehicle=name, received_s=received_s, phase=phase, x_m=x, y_m=y,
                               vx_mps=vx, vy_mps=vy, radius_m=radius, sigma_m=sigma,
                               path=_ahead(self._paths.get(name, ()), (x, y)))

    def path(self, payload: Mapping[str, object]) -> str | None:
        """One `groundstation.path/1` payload: kept as the peer's intent (None), or why not."""
        name, problem = self._vehicle(payload, schema.PATH, "path")
        if problem is not None:
            return problem
        waypoints = payload.get("waypoints")
        if not isinstance(waypoints, list) or not 0 < len(waypoints) <= MAX_WAYPOINTS:
            return f"peer {name!r} path: waypoints: a list of 1 to {MAX_WAYPOINTS} [x_m, y_m]"
        points: list[Point] = []
        for index, point in enumerate(waypoints):
            if not (isinstance(point, list) and len(point) == 2
                    and all(isinstance(v, int | float) and not isinstance(v, bool)
                            and math.isfinite(v) for v in point)):
                return f"peer {name!r} path: waypoints[{index}] is {point!r}: [x_m, y_m] needed"
            outside_m = self._outside_m(float(point[0]), float(point[1]))
            if outside_m > ROOM_MARGIN_M:
                return (f"peer {name!r} path: waypoints[{index}] is outside the room by "
                        f"{outside_m:.2f} m")
            points.append((float(point[0]), float(point[1])))
        self._paths[name] = tuple(points)
        return None

    def _vehicle(self, payload: Mapping[str, object], expected: str, what: str,
                 ) -> tuple[str, str | None]:
        """The peer's name, and why the payload is not a peer's `what` (None: it is)."""
        name = payload.get("vehicle")
        if not isinstance(name, str) or not schema.VEHICLE_NAME.fullmatch(name):
            return "", f"{what} from an unnamed vehicle: 'vehicle' is {name!r}"
        if payload.get("schema") != expected:
            return name, (f"peer {name!r} {what}: schema is {payload.get('schema')!r}, not "
                          f"{expected!r}")
        if name == self.own_vehicle:
            return name, (f"peer {name!r} {what}: another ground station publishes under this "
                          "vehicle's own name")
        return name, None

    def _outside_m(self, x_m: float, y_m: float) -> float:
        r = self._room
        return max(r.x_min_m - x_m, x_m - r.x_max_m, r.y_min_m - y_m, y_m - r.y_max_m, 0.0)

    def _implausible(self, name: str, peer_time_s: float, received_s: float, x: float,
                     y: float, vx: float, vy: float, sigma: float, radius: float) -> str | None:
        if sigma < 0:
            return f"estimate.sigma_m is {sigma:g}: not negative"
        if not 0 < radius <= MAX_BODY_RADIUS_M:
            return f"body_radius_m is {radius:g}: 0 to {MAX_BODY_RADIUS_M:g} m"
        outside_m = self._outside_m(x, y)
        if outside_m > ROOM_MARGIN_M:
            return (f"pose ({x:.2f}, {y:.2f}) m is outside the room by {outside_m:.2f} m "
                    f"(margin {ROOM_MARGIN_M:g} m)")
        speed = math.hypot(vx, vy)
        if speed > MAX_PEER_SPEED_MPS:
            return f"velocity {speed:.2f} m/s is impossible (at most {MAX_PEER_SPEED_MPS:g} m/s)"
        last = self._accepted.get(name)
        if last is None:
            return None
        # The peer's own clock times its motion; a restarted or repeated stamp falls back on
        # the arrival times.
        dt_s = peer_time_s - last.peer_time_s
        if dt_s <= 0:
            dt_s = max(0.0, received_s - last.received_s)
        jump_m = math.hypot(x - last.x_m, y - last.y_m)
        allowed_m = MAX_PEER_SPEED_MPS * dt_s + JUMP_SLACK_M + 3.0 * (sigma + last.sigma_m)
        if jump_m > allowed_m:
            return (f"pose jumped {jump_m:.2f} m in {dt_s:.2f} s from ({last.x_m:.2f}, "
                    f"{last.y_m:.2f}) (at most {allowed_m:.2f} m at {MAX_PEER_SPEED_MPS:g} m/s)")
        return None


def _ahead(path: tuple[Point, ...], at: Point) -> tuple[Point, ...]:
    """The waypoints after the segment of `path` nearest to `at` (the peer's place)."""
    if len(path) < 2:
        return path
    best, best_d2 = 0, math.inf
    for i, ((ax, ay), (bx, by)) in enumerate(itertools.pairwise(path)):
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        t = 0.0 if length2 == 0 else min(1.0, max(0.0, ((at[0] - ax) * dx + (at[1] - ay) * dy)
                                                 / length2))
        d2 = (ax + t * dx - at[0]) ** 2 + (ay + t * dy - at[1]) ** 2
        if d2 < best_d2:
            best, best_d2 = i, d2
    return path[best + 1:]


class PeerMailbox:
    """The `PeerInbox` port over the bus's raw samples (zenoh's threads, or an in-process bus).

    Bounded: the newest state of each of at most `MAX_PEERS` vehicles, and at most
    `MAX_WAITING_REJECTIONS` rejections (the oldest go, counted in the next poll's last one).
    """

    def __init__(self, own_vehicle: str, room: RoomLike, clock: Callable[[], float]) -> None:
        self._parser = PeerParser(own_vehicle, room)
        self._clock = clock  # arrival times for the jump check (monotonic)
        self._lock = threading.Lock()
        self._newest: dict[str, PeerObservation] = {}
        self._rejections: deque[str] = deque()
        self._rejections_dropped = 0
        self._names: set[str] = set()

    def offer(self, key: str, payload: bytes) -> None:
        """A sample on `groundstation/<vehicle>/state` or `.../path` (any thread)."""
        parts = key.split("/")
        topic = parts[-1] if len(parts) == 3 else ""
        if topic not in ("state", "path") or parts[1] == self._parser.own_vehicle:
            return  # not a peer's state or path: the subscription is wider than needed
        data = schema.decode_object(payload, max_bytes=MAX_PEER_BYTES, max_depth=MAX_PEER_DEPTH)
        if isinstance(data, str):
            self._reject(f"peer {parts[1]!r} {topic}: {data}")
            return
        if data.get("vehicle") != parts[1]:
            self._reject(f"peer {parts[1]!r} {topic}: 'vehicle' is {data.get('vehicle')!r}, "
                         f"not the key's {parts[1]!r}")
            return
        with self._lock:
            if parts[1] not in self._names and len(self._names) >= MAX_PEERS:
                verdict: PeerObservation | str | None = (
                    f"peer {parts[1]!r} {topic}: more than {MAX_PEERS} vehicles on the bus")
            elif topic == "path":
                verdict = self._parser.path(data)
            else:
                verdict = self._parser.state(data, self._clock())
            if isinstance(verdict, str):
                self._reject_locked(verdict)
                return
            self._names.add(parts[1])
            if verdict is not None:
                self._newest[verdict.vehicle] = verdict

    def poll(self, now_s: float) -> tuple[tuple[PeerObservation, ...], tuple[str, ...]]:
        with self._lock:
            newest, self._newest = self._newest, {}
            rejections = tuple(self._rejections)
            if self._rejections_dropped:
                rejections += (f"and {self._rejections_dropped} more peer payload(s) rejected",)
            self._rejections.clear()
            self._rejections_dropped = 0
        return (tuple(dataclasses.replace(o, received_s=now_s) for o in newest.values()),
                rejections)

    def _reject(self, message: str) -> None:
        with self._lock:
            self._reject_locked(message)

    def _reject_locked(self, message: str) -> None:
        if len(self._rejections) >= MAX_WAITING_REJECTIONS:
            self._rejections.popleft()
            self._rejections_dropped += 1
        self._rejections.append(message)
