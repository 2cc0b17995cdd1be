"""What the ground station sends an autopilot that estimates and controls for itself.

Pure: the mapping of the core's normalized `Command` to a velocity setpoint, and of a
room-frame position (a tile fix) to VISION_POSITION_ESTIMATE's pose and covariance.

Velocity setpoints. The core's PD loops are designed on eq. (1), whose commands V_in drive a
plant that settles at `gain x V_in`: metres per second forward and left, a climb rate of
`altitude.gain` m/s, a yaw rate of `yaw.gain` rad/s (both integrating axes reach a rate, not
a value). `velocity_setpoint` sends that steady-state velocity: the autopilot's own velocity
loop is asked for what eq. (1)'s plant would reach, so the loops see eq. (1)'s gains in
setpoint mode as with sticks.

Gains alone are not the plant, though: an autopilot tracks a velocity in a fraction of a
second, eq. (1) takes `time_constant_s` (1.05 s horizontally), and PD gains tuned for the slow
plant oscillate on the fast one (seen on the emulated ArduCopter: +-0.2 m at 0.25 Hz in a
hold). `ModelShaper` therefore sends what eq. (1) would do *now*: each axis's first-order lag
K / (T s + 1) run on the commands, exact for a command held over each tick (the zero-order
hold). The autopilot then follows the model's velocity, and the chain the loops see is eq. (1)
followed by the autopilot's fast closed loop (`setpoint_shaping = "model"`, the default;
`"gain"` sends the steady state alone).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.control.plant import PlantParams
from groundstation.link.mavlink.telemetry import room_from_ned, room_yaw_from_ned_yaw
from groundstation.types import Command


@dataclass(frozen=True, slots=True)
class VelocitySetpoint:
    """Body-frame velocity (FRD: forward, right, down) and yaw rate (clockwise), SI units."""

    forward_mps: float
    right_mps: float
    down_mps: float
    yaw_rate_cw_rad_s: float

    def in_local_ned(self, yaw_ned_rad: float) -> tuple[float, float, float]:
        """The velocity in local NED for a vehicle heading `yaw_ned_rad`."""
        c, s = math.cos(yaw_ned_rad), math.sin(yaw_ned_rad)
        return (c * self.forward_mps - s * self.right_mps,
                s * self.forward_mps + c * self.right_mps, self.down_mps)


def velocity_setpoint(cmd: Command, plant: PlantParams) -> VelocitySetpoint:
    """The steady-state velocity eq. (1) gives for a (limited) command (module note)."""
    return VelocitySetpoint(
        forward_mps=plant.x.gain * cmd.forward,
        right_mps=-plant.y.gain * cmd.left,
        down_mps=-plant.altitude.gain * cmd.up,
        yaw_rate_cw_rad_s=-plant.yaw.gain * cmd.yaw_ccw,
    )


class ModelShaper:
    """Eq. (1)'s velocity response to the commands, one first-order lag per axis (module
    note); `reset` when the vehicle is not (yet) flown by the ground station."""

    def __init__(self, plant: PlantParams) -> None:
        self._axes = (plant.x, plant.y, plant.altitude, plant.yaw)
        self._state = [0.0, 0.0, 0.0, 0.0]  # forward, left, up (m/s), yaw ccw (rad/s)
        self._time_s: float | None = None

    def reset(self) -> None:
        self._state = [0.0, 0.0, 0.0, 0.0]
        self._time_s = None

    def step(self, cmd: Command, time_s: float) -> VelocitySetpoint:
        """The model's velocity once `cmd` has been held for the time since the previous
        call (the tick period): where eq. (1) gets to by the time this command is replaced.
        The autopilot's own lag is then partly made up by this one-tick lead."""
        dt_s = 0.0 if self._time_s is None else max(0.0, time_s - self._time_s)
        self._time_s = time_s
        inputs = (cmd.forward, cmd.left, cmd.up, cmd.yaw_ccw)
        for i, (axis, u) in enumerate(zip(self._axes, inputs, strict=True)):
            settle = 1.0 - math.exp(-dt_s / axis.time_constant_s)
            self._state[i] += settle * (axis.gain * u - self._state[i])
        forward, left, up, yaw_ccw = self._state
        return VelocitySetpoint(forward, -left, -up, -yaw_ccw)


@dataclass(frozen=True, slots=True)
class VisionSigmas:
    """One-sigma errors of a tile fix of quality 1; a fix of quality q is trusted 1 / q as
    little (q floored at `min_quality`)."""

    xy_m: float = 0.03
    z_m: float = 0.10
    yaw_rad: float = 0.03
    tilt_rad: float = 0.10  # roll and pitch are the autopilot's own, sent back unchanged
    min_quality: float = 0.1


def vision_pose(x_m: float, y_m: float, altitude_m: float, yaw_rad: float, quality: float,
                tilt_rad: tuple[float, float], sigmas: VisionSigmas,
                ) -> tuple[tuple[float, float, float], tuple[float, float, float],
                           tuple[float, float, float, float, float, float]]:
    """(north, east, down), (roll, pitch, yaw NED) and the six variances of a room-frame
    position of fix `quality`; roll and pitch are the vehicle's own (`tilt_rad`).

    The room-to-NED maps are `mavlink.telemetry`'s (their own inverses): north = x,
    east = -y, down = -altitude, yaw_ned = -yaw_room.
    """
    scale = 1.0 / max(quality, sigmas.min_quality)
    xy = (scale * sigmas.xy_m) ** 2
    z = (scale * sigmas.z_m) ** 2
    yaw = (scale * sigmas.yaw_rad) ** 2
    tilt = sigmas.tilt_rad ** 2
    return (room_from_ned(x_m, y_m, altitude_m),
            (*tilt_rad, room_yaw_from_ned_yaw(yaw_rad)), (xy, xy, z, tilt, tilt, yaw))
