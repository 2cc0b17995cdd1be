"""What the drone measures about itself: body velocities, height, attitude, with noise.

The AR.Drone 2.0 measures its body-frame ground velocity with the bottom camera (optical
flow) and its height with an ultrasound sensor; the IMU gives the attitude. Each reading is
the truth plus white Gaussian noise when that noise is enabled, drawn from the sensors' own
random stream, so turning noise on or off never changes the flown trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.types import wrap_angle_rad
from sim_bridge.config import SimConfig
from sim_bridge.dynamics import KinematicState


@dataclass(frozen=True, slots=True)
class FlowMeasurement:
    """Body-frame ground velocity (x forward, y left) and height above the floor."""

    v_forward_mps: float
    v_left_mps: float
    ground_distance_m: float
    valid: bool  # False on the floor, where optical flow means nothing


@dataclass(frozen=True, slots=True)
class AttitudeMeasurement:
    """Attitude in the project's convention (roll right-down, pitch nose-up, yaw CCW from +x)."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_radps: float
    pitch_rate_radps: float
    yaw_rate_radps: float


class TelemetrySensors:
    """Noisy readings of the true kinematic state."""

    def __init__(self, config: SimConfig, rng: np.random.Generator) -> None:
        self._rng = rng
        self._velocity_std = config.velocity_noise.std_mps if config.velocity_noise.enabled else 0.0
        self._altitude_std = config.altitude_noise.std_m if config.altitude_noise.enabled else 0.0
        self._attitude_std = config.attitude_noise.std_rad if config.attitude_noise.enabled else 0.0

    def _noise(self, std: float, n: int) -> list[float]:
        if std <= 0:
            return [0.0] * n
        return [float(v) for v in self._rng.normal(0.0, std, n)]

    def flow(self, state: KinematicState, *, airborne: bool) -> FlowMeasurement:
        nf, nl = self._noise(self._velocity_std, 2)
        (nh,) = self._noise(self._altitude_std, 1)
        return FlowMeasurement(
            v_forward_mps=state.v_forward_mps + nf,
            v_left_mps=state.v_left_mps + nl,
            ground_distance_m=max(0.0, state.pose.z_m + nh),
            valid=airborne,
        )

    def attitude(self, state: KinematicState) -> AttitudeMeasurement:
        nr, np_, ny = self._noise(self._attitude_std, 3)
        pose = state.pose
        return AttitudeMeasurement(
            roll_rad=pose.roll_rad + nr,
            pitch_rad=pose.pitch_rad + np_,
            yaw_rad=wrap_angle_rad(pose.yaw_rad + ny),
            roll_rate_radps=state.roll_rate_radps,
            pitch_rate_radps=state.pitch_rate_radps,
            yaw_rate_radps=state.yaw_rate_radps,
        )
