"""SET_POSITION_TARGET_LOCAL_NED as the autopilots read it, and the stream's freshness.

`target_of(message, estimate)` turns one message into the inner loops' `Target` in local
NED, or says why it is refused:

- type_mask: position (x, y, z), velocity (vx, vy, vz), or both (the velocity is then the
  feed-forward); x and y (and vx and vy) come as a pair; z alone (or vz) with the horizontal
  part ignored holds the horizontal position. Accelerations and force are ignored (bits
  ignored, as a velocity or position controller does). Yaw, or yaw rate, or neither (the
  heading is held).
- frames: MAV_FRAME_LOCAL_NED (absolute), MAV_FRAME_LOCAL_OFFSET_NED (position relative to
  the vehicle, NED axes), MAV_FRAME_BODY_NED and MAV_FRAME_BODY_OFFSET_NED (relative to the
  vehicle, axes rotated by its heading: x forward, y right; velocities too). Any other frame:
  refused, as PX4 and ArduPilot refuse it.

`SetpointStream` keeps the arrival times: PX4 engages OFFBOARD only while setpoints arrive
faster than `PX4_MIN_RATE_HZ` (the last one younger than 0.5 s: PX4's commander checks that
the proof of life is recent, so a client that starts offboard right after its stream began,
as MAVSDK does, is accepted); it leaves after COM_OF_LOSS_T, and ArduPilot times a velocity
target out after GUID_TIMEOUT (both read by the caller).
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.autopilot_control import Target
from sim_bridge.mavlink.external_nav import VehicleEstimate

PX4_MIN_RATE_HZ = 2.0  # OFFBOARD needs setpoints faster than this

_POSITION = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
)
_VELOCITY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
)
_BODY = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED)
_RELATIVE = (mavlink.MAV_FRAME_LOCAL_OFFSET_NED, *_BODY)
FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, *_RELATIVE)


def _pair(mask: int, both: int) -> bool | None:
    """True: the pair is used; False: ignored; None: half of a pair (refused)."""
    ignored = mask & both
    if ignored not in (0, both):
        return None
    return ignored == 0


def target_of(m: Any, estimate: VehicleEstimate) -> Target | str:
    """The target one SET_POSITION_TARGET_LOCAL_NED asks for, or why it is refused."""
    frame, mask = int(m.coordinate_frame), int(m.type_mask)
    if frame not in FRAMES:
        return f"frame {frame} not supported"
    use_pos, use_vel = _pair(mask, _POSITION), _pair(mask, _VELOCITY)
    if use_pos is None or use_vel is None:
        return "x and y (vx and vy) must come as a pair"
    use_z = not mask & mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
    use_vz = not mask & mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    use_yaw = not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    use_rate = not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    values = [v for v, used in ((m.x, use_pos), (m.y, use_pos), (m.z, use_z), (m.vx, use_vel),
                                (m.vy, use_vel), (m.vz, use_vz), (m.yaw, use_yaw),
                                (m.yaw_rate, use_rate)) if used]
    if not all(math.isfinite(v) for v in values):
        return "a used field is not finite"
    if not (use_pos or use_vel or use_z or use_vz or use_yaw or use_rate):
        return "every field ignored"
    north, east, down = estimate.position_ned_m
    yaw = estimate.yaw_ned_rad
    c, s = (math.cos(yaw), math.sin(yaw)) if frame in _BODY else (1.0, 0.0)

    def rotate(x: float, y: float) -> tuple[float, float]:
        return c * x - s * y, s * x + c * y

    relative = frame in _RELATIVE
    ne: tuple[float, float] | None = None
    if use_pos:
        dn, de = rotate(m.x, m.y)
        ne = (north + dn, east + de) if relative else (dn, de)
    elif not use_vel:
        ne = (north, east)  # nothing horizontal asked: hold where it is
    vel = rotate(m.vx, m.vy) if use_vel else (0.0, 0.0)
    target_down = (down + m.z if relative else m.z) if use_z else None
    return Target(
        north_east_m=ne,
        velocity_ne_mps=vel,
        down_m=target_down,
        climb_down_mps=m.vz if use_vz else 0.0,
        yaw_rad=(yaw + m.yaw if frame in _BODY else m.yaw) if use_yaw else None,
        yaw_rate_radps=m.yaw_rate if use_rate else 0.0,
    )


def velocity_only(target: Target) -> bool:
    """A target with no position in it (ArduCopter's velocity control, which times out)."""
    return target.north_east_m is None


class SetpointStream:
    """Arrival times of the accepted setpoints."""

    def __init__(self) -> None:
        self.last_s = -math.inf

    def note(self, t_s: float) -> None:
        self.last_s = t_s

    def age_s(self, t_s: float) -> float:
        return t_s - self.last_s

    def proven(self, t_s: float) -> bool:
        """Streaming above 2 Hz now (PX4's condition to engage OFFBOARD)."""
        return self.age_s(t_s) <= 1.0 / PX4_MIN_RATE_HZ
