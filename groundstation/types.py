"""Values that cross layers. Units and frames are in every name.

Frames (see docs/frames.md): the room frame is right-handed with x, y on the floor and z up,
origin at the centre of tile (0, 0); yaw is counter-clockwise from +x, wrapped to (-pi, pi].
The body frame is x forward, y left, z up. Roll is positive right side down, pitch positive
nose up (MAVLink ATTITUDE convention); body-to-room rotation is yaw, then pitch, then roll.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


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
