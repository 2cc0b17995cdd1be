"""Kinematics on eq. (1): step response, dead time, tilt signs, heading, floor; the velocity
axes' float stepping is the matrix form's, bit for bit."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from groundstation.control.plant import DiscretePlant, PlantParams
from groundstation.types import Command
from sim_bridge.dynamics import GRAVITY_MPS2, QuadrotorDynamics

DT_S = 0.005


def _fly(dyn: QuadrotorDynamics, command: Command, seconds: float) -> list[tuple[float, float]]:
    """Hold `command`; (time, forward velocity) after each step."""
    out = []
    for k in range(1, round(seconds / DT_S) + 1):
        dyn.step(command, 0.0, 0.0)
        out.append((k * DT_S, dyn.state().v_forward_mps))
    return out


def test_forward_step_is_eq1_first_order_with_dead_time() -> None:
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 0.0, 0.0, 0.0)
    trace = _fly(dyn, Command(forward=0.2), 3.0)
    final = 7.27 * 0.2
    assert all(abs(v) < 1e-12 for t, v in trace if t <= 0.1 + 1e-9)  # the 0.1 s dead time
    for t, v in trace[20:]:
        assert v == pytest.approx(final * (1 - math.exp(-(t - 0.1) / 1.05)), rel=1e-9, abs=1e-12)
    t63 = next(t for t, v in trace if v >= final * (1 - math.exp(-1)))
    assert t63 == pytest.approx(1.15, abs=1.5 * DT_S)  # 0.1 s dead time + 1.05 s


def test_tilt_signs_follow_the_aerospace_convention() -> None:
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 0.0, 0.0, 0.0)
    _fly(dyn, Command(forward=0.2), 0.2)
    pitch = dyn.state().pose.pitch_rad
    assert pitch < 0  # accelerating forward: nose down
    accel = 7.27 * 0.2 / 1.05 * math.exp(-(0.2 - 0.1) / 1.05)
    assert pitch == pytest.approx(-math.atan(accel / GRAVITY_MPS2), rel=0.02)
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 0.0, 0.0, 0.0)
    _fly(dyn, Command(left=0.2), 0.2)
    assert dyn.state().pose.roll_rad < 0  # accelerating left: left side down
    _fly(dyn, Command(), 0.2)
    assert dyn.state().pose.roll_rad > 0  # braking a leftward motion: right side down


def test_body_velocity_is_rotated_by_the_heading() -> None:
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 1.0, 2.0, math.pi / 2)  # facing +y
    _fly(dyn, Command(forward=0.1), 6.0)
    s = dyn.state()
    assert s.vy_mps == pytest.approx(0.727, rel=0.01)
    assert abs(s.vx_mps) < 1e-9
    assert s.pose.y_m > 2.0 + 3.0 and s.pose.x_m == pytest.approx(1.0, abs=1e-9)


def test_yaw_command_turns_counter_clockwise() -> None:
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 0.0, 0.0, 0.0)
    _fly(dyn, Command(yaw_ccw=0.1), 1.0)
    s = dyn.state()
    assert s.yaw_rate_radps == pytest.approx(0.294, rel=0.01)
    assert s.pose.yaw_rad > 0


def test_wind_moves_the_drone_and_the_flow_sees_it_in_the_body_frame() -> None:
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 0.0, 0.0, math.pi / 2)  # facing +y
    for _ in range(200):
        dyn.step(Command(), 0.1, 0.0)  # wind towards +x, the drone's right
    s = dyn.state()
    assert s.pose.x_m == pytest.approx(0.1 * 199.5 * DT_S, rel=1e-6)  # trapezoidal, from rest
    assert s.v_left_mps == pytest.approx(-0.1)
    assert s.v_forward_mps == pytest.approx(0.0, abs=1e-12)
    assert s.pose.roll_rad == 0.0  # the wind is no acceleration of the plant


def test_the_floor_stops_a_descent() -> None:
    dyn = QuadrotorDynamics(PlantParams(), DT_S, 0.0, 0.0, 0.0)
    for _ in range(400):
        dyn.step(Command(up=-1.0), 0.0, 0.0)
    assert dyn.altitude_m == 0.0


def test_a_velocity_axis_steps_exactly_as_its_array_form() -> None:
    """One-state plants step on floats (speed): the numbers must be those of the matrix
    form x = Phi x + Gamma1 u[k-d] + Gamma0 u[k-d+1], bit for bit, -0.0 included."""
    plant = DiscretePlant(PlantParams().x, DT_S)
    rng = np.random.default_rng(3)
    inputs = [*rng.normal(0.0, 0.5, 400), 0.0, -0.0, *(1e-300 * rng.normal(size=50)), -0.0]
    x = np.zeros(1)
    history = [0.0] * (plant._d + 1)
    for u in inputs:
        history = [*history[1:], float(u)]
        x = plant._phi @ x + plant._gamma1 * history[0] + plant._gamma0 * history[1]
        y = plant.step(float(u))
        assert struct.pack("<d", y) == struct.pack("<d", float(plant._c @ x))
        assert struct.pack("<d", plant.output) == struct.pack("<d", float(plant._c @ x))
