"""Rigid-body kinematics of the simulated quadrotor driven by the identified plant, eq. (1).

    H_x(s) = H_y(s) = 7.27 / (1.05 s + 1) e^{-0.1 s}    forward / left command -> body velocity
    H_altitude(s)   = 0.72 / (s (0.23 s + 1)) e^{-0.1 s}  vertical command -> height
    H_yaw(s)        = 2.94 / (s (0.031 s + 1)) e^{-0.1 s} yaw command -> heading

Each axis is the control core's exact zero-order-hold `DiscretePlant` (shared, not a copy),
stepped at the physics rate with the latest command held. The body velocities are rotated
into the room frame by the heading and integrated (trapezoidal) into the position, plus a
ground-velocity disturbance (drift, gusts) from outside.

Roll and pitch are not in eq. (1): a quadrotor accelerates by tilting its thrust, so the
attitude is the small-angle tilt that produces the body-frame horizontal acceleration of the
plant, in the aerospace convention of ground-pattern.md:

    pitch = -atan(a_forward / g)   (accelerating forward needs the nose down)
    roll  = -atan(a_left / g)      (accelerating left needs the left side down, roll < 0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.control.plant import DiscretePlant, PlantParams
from groundstation.types import Command, Pose, wrap_angle_rad

GRAVITY_MPS2 = 9.80665


@dataclass(frozen=True, slots=True)
class KinematicState:
    """The true state after a physics step: pose plus velocities."""

    pose: Pose
    vx_mps: float  # room frame, over ground
    vy_mps: float
    vz_mps: float
    v_forward_mps: float  # body frame, over ground (what optical flow measures)
    v_left_mps: float
    roll_rate_radps: float
    pitch_rate_radps: float
    yaw_rate_radps: float  # counter-clockwise positive


class QuadrotorDynamics:
    """The four plants of eq. (1) and the pose they drive, one fixed step at a time."""

    def __init__(
        self, plant: PlantParams, dt_s: float, x_m: float, y_m: float, yaw_rad: float
    ) -> None:
        self.dt_s = dt_s
        self._forward = DiscretePlant(plant.x, dt_s)
        self._left = DiscretePlant(plant.y, dt_s)
        self._altitude = DiscretePlant(plant.altitude, dt_s)
        self._heading = DiscretePlant(plant.yaw, dt_s)
        self._yaw0_rad = yaw_rad
        self._x_m, self._y_m = x_m, y_m
        # The plants' outputs after the last step (each plant returns its own from `step`).
        self._f = self._l = self._z = self._psi = 0.0
        self._wind = (0.0, 0.0)
        self._roll_rad = self._pitch_rad = 0.0
        self._roll_rate = self._pitch_rate = 0.0
        self._refresh_room_velocity()

    def step(self, command: Command, wind_x_mps: float, wind_y_mps: float) -> None:
        """Hold `command` for one period; the wind is a room-frame ground-velocity offset."""
        f0, l0 = self._f, self._l
        vx0, vy0 = self._v_room
        self._f = f1 = self._forward.step(command.forward)
        self._l = l1 = self._left.step(command.left)
        self._z = self._altitude.step(command.up)
        self._psi = self._heading.step(command.yaw_ccw)
        self._wind = (wind_x_mps, wind_y_mps)
        self._refresh_room_velocity()
        vx1, vy1 = self._v_room
        self._x_m += 0.5 * (vx0 + vx1) * self.dt_s
        self._y_m += 0.5 * (vy0 + vy1) * self.dt_s
        if self._z < 0.0:  # the floor
            self._altitude.reset(0.0)
            self._z = 0.0
        roll = -math.atan((l1 - l0) / self.dt_s / GRAVITY_MPS2)
        pitch = -math.atan((f1 - f0) / self.dt_s / GRAVITY_MPS2)
        self._roll_rate = (roll - self._roll_rad) / self.dt_s
        self._pitch_rate = (pitch - self._pitch_rad) / self.dt_s
        self._roll_rad, self._pitch_rad = roll, pitch

    def rest_on_floor(self) -> None:
        """Landed: no motion, no input in the pipeline, level, the heading kept."""
        yaw = self.yaw_rad
        for plant in (self._forward, self._left, self._altitude, self._heading):
            plant.reset(0.0)
        self._f = self._l = self._z = self._psi = 0.0
        self._yaw0_rad = yaw
        self._wind = (0.0, 0.0)
        self._roll_rad = self._pitch_rad = self._roll_rate = self._pitch_rate = 0.0
        self._refresh_room_velocity()

    def _refresh_room_velocity(self) -> None:
        """The heading, its cosine and sine and the room-frame velocity, worked out once after
        each change of heading, body velocity or wind (the next step starts from them)."""
        self._yaw_rad = yaw = wrap_angle_rad(self._yaw0_rad + self._psi)
        self._cos_sin = c, s = math.cos(yaw), math.sin(yaw)
        wind_x, wind_y = self._wind
        self._v_room = (c * self._f - s * self._l + wind_x, s * self._f + c * self._l + wind_y)

    @property
    def altitude_m(self) -> float:
        return self._z

    @property
    def climb_rate_mps(self) -> float:
        return self._altitude.rate

    @property
    def yaw_rad(self) -> float:
        return self._yaw_rad

    def state(self) -> KinematicState:
        yaw = self._yaw_rad
        f, left = self._f, self._l
        vx, vy = self._v_room
        # Ground velocity seen from the body: the plant's own plus the wind, rotated back.
        c, s = self._cos_sin
        wx, wy = self._wind
        return KinematicState(
            pose=Pose(self._x_m, self._y_m, self.altitude_m, self._roll_rad, self._pitch_rad, yaw),
            vx_mps=vx,
            vy_mps=vy,
            vz_mps=self._altitude.rate,
            v_forward_mps=f + c * wx + s * wy,
            v_left_mps=left - s * wx + c * wy,
            roll_rate_radps=self._roll_rate,
            pitch_rate_radps=self._pitch_rate,
            yaw_rate_radps=self._heading.rate,
        )
