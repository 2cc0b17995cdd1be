"""Values that cross layers. Units and frames are in every name.

Frames (see docs/frames.md): the room frame is right-handed with x, y on the floor and z up,
origin at the centre of tile (0, 0); yaw is counter-clockwise from +x, wrapped to (-pi, pi].
The body frame is x forward, y left, z up. Roll is positive right side down, pitch positive
nose up (MAVLink ATTITUDE convention); body-to-room rotation is yaw, then pitch, then roll.
"""

from __future__ import annotations

import enum
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray


def wrap_angle_rad(angle_rad: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, math.tau)
    return math.pi if wrapped == -math.pi else wrapped


@dataclass(frozen=True, slots=True)
class Pose:
    """The drone's full pose in the room frame."""

    x_m: float
    y_m: float
    z_m: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0


@dataclass(frozen=True, slots=True)
class Command:
    """Normalized commands V_in of eq. (1), each in [-1, 1], in the body frame.

    `forward` and `left` are horizontal velocity references (x forward, y left), `up` the
    vertical speed reference, `yaw_ccw` the yaw-rate reference (counter-clockwise positive).
    Each link maps these to its own wire convention.
    """

    forward: float = 0.0
    left: float = 0.0
    up: float = 0.0
    yaw_ccw: float = 0.0

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.forward, self.left, self.up, self.yaw_ccw))


HOVER = Command()


def limited_command(cmd: Command) -> Command:
    """The command a link may put on the wire: finite, each component clamped to [-1, 1].

    A command with any non-finite component becomes HOVER as a whole (never encode NaN, and
    never fly half of a broken command); callers count the two cases with `Command.is_finite`
    and by comparing the result.
    """
    if not cmd.is_finite():
        return HOVER
    return Command(*(min(1.0, max(-1.0, v)) for v in (cmd.forward, cmd.left, cmd.up, cmd.yaw_ccw)))


class FlightState(enum.StrEnum):
    """What the vehicle says it is doing, whatever its protocol."""

    UNKNOWN = "unknown"
    LANDED = "landed"
    TAKING_OFF = "taking_off"
    FLYING = "flying"
    LANDING = "landing"
    EMERGENCY = "emergency"


@dataclass(frozen=True, slots=True)
class Telemetry:
    """One telemetry sample, already in the project's frames (converted at the link's edge).

    `time_s` is the ground station's monotonic clock when the sample was received; when the
    sample merges several wire messages it is the receive time of the *oldest* contributing
    one, so a stalled part of the stream makes the whole sample age. Attitude follows
    types.py's frame note (roll right side down, pitch nose up, yaw counter-clockwise from
    room +x). Velocities are in the heading frame (x forward, y left, z up; roll and pitch
    left out), which is how both the AR.Drone and a MAVLink autopilot report them once
    rotated by yaw. `battery_pct` is None when the vehicle does not report it.
    `position_room_m` is the vehicle's own position estimate in the room frame (a MAVLink
    autopilot's LOCAL_POSITION_NED; None without one). `handed_over` is True once the
    vehicle left the mode the ground station flies it in without being asked (a pilot took
    over): the link sends no more motion commands.
    """

    time_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    altitude_m: float
    vx_body_mps: float
    vy_body_mps: float
    vz_mps: float
    battery_pct: float | None
    armed: bool
    flight_state: FlightState
    position_room_m: tuple[float, float, float] | None = None
    handed_over: bool = False


Decode = Callable[[], "NDArray[np.uint8] | None"]
"""Turns a frame's encoded bytes into its image; None for a broken frame (counted by it)."""


@dataclass(frozen=True, slots=True, eq=False)
class CameraFrame:
    """One bottom-camera image, decoded when it is first looked at.

    `pixels` is the image, or a `Decode` of its encoded bytes: a JPEG is decoded by the
    first read of `image`, in that reader's thread (the localization worker's, not the event
    loop), and only if someone reads it (frames overwritten unread cost nothing). The
    result is kept. `image` is uint8, H x W grey or H x W x 3 BGR (OpenCV's order); None
    when the frame was broken. `capture_time_s` is when the camera took it and
    `receive_time_s` when the ground station had it, both on the ground station's
    monotonic clock; `sequence` counts frames of one stream (gaps are dropped frames).
    """

    pixels: NDArray[np.uint8] | Decode
    capture_time_s: float
    receive_time_s: float
    sequence: int
    _decoded: list[NDArray[np.uint8] | None] = field(default_factory=list, init=False,
                                                     repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    @property
    def image(self) -> NDArray[np.uint8] | None:
        if not callable(self.pixels):
            return self.pixels
        with self._lock:  # two readers at once decode once
            if not self._decoded:
                self._decoded.append(self.pixels())
            return self._decoded[0]


@dataclass(frozen=True, slots=True)
class RangeReading:
    """One sweep of the range sensor, relative to the drone's body.

    Bearings are counter-clockwise from the forward axis (the room's yaw convention), in
    radians. `bearings_rad[i]` saw something at `distances_m[i]`; `clear_bearings_rad` are the
    sectors that saw nothing out to `max_range_m`. Each sector is `sector_width_rad` wide.
    Sectors without a valid reading are in neither list.
    """

    time_s: float
    bearings_rad: tuple[float, ...]
    distances_m: tuple[float, ...]
    clear_bearings_rad: tuple[float, ...]
    min_range_m: float
    max_range_m: float
    sector_width_rad: float

    def hits(self) -> list[tuple[float, float]]:
        """(bearing_rad, distance_m) of every sector that saw an obstacle."""
        return list(zip(self.bearings_rad, self.distances_m, strict=True))


@dataclass(frozen=True, slots=True)
class OperatorGoal:
    """An operator asks the drone to fly to (x_m, y_m) in the room frame."""

    vehicle: str
    x_m: float
    y_m: float
    request_id: str = ""


@dataclass(frozen=True, slots=True)
class OperatorLand:
    """An operator asks the drone to land where it is."""

    vehicle: str
    request_id: str = ""


@dataclass(frozen=True, slots=True)
class OperatorAbort:
    """An operator aborts the mission: stop moving now, hold position, then land."""

    vehicle: str
    request_id: str = ""


@dataclass(frozen=True, slots=True)
class OperatorKill:
    """An operator terminates the flight: the motors stop, in the air too (confirmed)."""

    vehicle: str
    request_id: str = ""


OperatorCommand = OperatorGoal | OperatorLand | OperatorAbort | OperatorKill
