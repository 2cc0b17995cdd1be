"""Commands to velocity setpoints (eq. (1)'s gains and lags) and positions to
VISION_POSITION_ESTIMATE's pose, checked against the formulas written out."""

from __future__ import annotations

import math

import pytest

from groundstation.control.plant import PlantParams
from groundstation.link.mavlink.setpoints import (
    ModelShaper,
    VisionSigmas,
    velocity_setpoint,
    vision_pose,
)
from groundstation.types import Command

PLANT = PlantParams()
TICK_S = 1 / 15


def test_the_steady_state_of_eq_1_in_frd() -> None:
    setpoint = velocity_setpoint(Command(forward=0.1, left=0.2, up=0.5, yaw_ccw=-0.25), PLANT)
    assert (setpoint.forward_mps, setpoint.right_mps, setpoint.down_mps,
            setpoint.yaw_rate_cw_rad_s) == pytest.approx((0.727, -1.454, -0.36, 0.735))


def test_the_model_lags_each_axis_as_eq_1_does() -> None:
    shaper = ModelShaper(PLANT)
    held = Command(forward=0.1, up=0.5, yaw_ccw=0.2)
    assert shaper.step(held, 0.0).forward_mps == 0.0  # from rest
    ticks = round(PLANT.x.time_constant_s / TICK_S)
    for k in range(1, ticks + 1):
        setpoint = shaper.step(held, k * TICK_S)
    t_s = ticks * TICK_S
    assert setpoint.forward_mps == pytest.approx(
        0.1 * PLANT.x.gain * (1 - math.exp(-t_s / PLANT.x.time_constant_s)))  # ~63 %
    assert setpoint.down_mps == pytest.approx(-0.5 * PLANT.altitude.gain, rel=1e-2)
    assert setpoint.yaw_rate_cw_rad_s == pytest.approx(-0.2 * PLANT.yaw.gain)
    shaper.reset()
    assert shaper.step(held, 10.0).forward_mps == 0.0


def test_a_position_in_local_ned_with_its_trust() -> None:
    position, attitude, variances = vision_pose(1.0, 2.0, 1.2, math.pi / 2, 0.5, (0.01, 0.02),
                                                VisionSigmas())
    assert position == (1.0, -2.0, -1.2)
    assert attitude == pytest.approx((0.01, 0.02, -math.pi / 2))
    assert variances == pytest.approx((0.06 ** 2, 0.06 ** 2, 0.2 ** 2, 0.01, 0.01, 0.06 ** 2))
    worst = vision_pose(0.0, 0.0, 0.0, 0.0, 0.0, (0.0, 0.0), VisionSigmas())[2]
    assert worst[0] == pytest.approx(0.3 ** 2)  # quality floored at 0.1
