"""The plant models of eq. (1): exact discrete steps against the analytic responses."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from groundstation.control.plant import (
    AxisPlant,
    DiscretePlant,
    PlantParams,
    continuous_tf,
    position_plant,
)

H_X = PlantParams().x
H_YAW = PlantParams().yaw


def _step_response(plant: DiscretePlant, ticks: int, u: float = 1.0) -> np.ndarray:
    """Outputs y[0..ticks] for a unit step applied from t = 0."""
    outputs = [plant.output]
    for _ in range(ticks):
        outputs.append(plant.step(u))
    return np.array(outputs)


def _first_order_step(t_s: np.ndarray, plant: AxisPlant) -> np.ndarray:
    late = np.clip(t_s - plant.delay_s, 0.0, None)
    response: np.ndarray = plant.gain * (1.0 - np.exp(-late / plant.time_constant_s))
    return response


def test_velocity_reaches_63_percent_one_time_constant_after_the_delay() -> None:
    # 0.1 s + 1.05 s = 1.15 s is 23 samples of 50 ms: y = 7.27 (1 - e^-1) = 4.5955 m/s.
    plant = DiscretePlant(H_X, 0.05)
    outputs = _step_response(plant, 23)
    assert outputs[23] == pytest.approx(7.27 * (1.0 - math.exp(-1.0)), abs=1e-9)
    assert outputs[23] == pytest.approx(4.5955, abs=1e-4)
    assert outputs[2] == 0.0  # still inside the dead time at 0.1 s


def test_loop_period_step_matches_analytic_with_fractional_delay() -> None:
    # At 15 Hz the 0.1 s delay is 1.5 samples; every sample still lands on the curve.
    dt = 1.0 / 15.0
    outputs = _step_response(DiscretePlant(H_X, dt), 60)
    times = np.arange(61) * dt
    np.testing.assert_allclose(outputs, _first_order_step(times, H_X), atol=1e-9)


def test_yaw_at_5_ms_follows_the_delayed_ramp() -> None:
    # H_yaw = 2.94 / (s (0.031 s + 1)) e^{-0.1 s}, identified at 5 ms: 20 samples of delay.
    dt = 0.005
    plant = DiscretePlant(H_YAW, dt)
    assert plant.delay_samples == pytest.approx(20.0)
    outputs = _step_response(plant, 400)
    late = np.clip(np.arange(401) * dt - 0.1, 0.0, None)
    tau = H_YAW.time_constant_s
    expected = H_YAW.gain * (late - tau * (1.0 - np.exp(-late / tau)))
    np.testing.assert_allclose(outputs, expected, atol=1e-9)
    assert plant.rate == pytest.approx(H_YAW.gain * (1.0 - math.exp(-(2.0 - 0.1) / tau)))


def test_position_plant_integrates_the_velocity_plant() -> None:
    dt = 1.0 / 15.0
    velocity = DiscretePlant(H_X, dt)
    position = DiscretePlant(position_plant(H_X), dt)
    rng = np.random.default_rng(4)
    for u in rng.uniform(-0.2, 0.2, 100):
        velocity.step(float(u))
        position.step(float(u))
        assert position.rate == pytest.approx(velocity.output, abs=1e-12)
    with pytest.raises(ValueError, match="velocity plant"):
        position_plant(H_YAW)


@pytest.mark.parametrize("plant", [H_X, PlantParams().altitude, H_YAW, position_plant(H_X)])
def test_frequency_response_is_the_transform_of_the_impulse_response(plant: AxisPlant) -> None:
    dt = 1.0 / 15.0
    model = DiscretePlant(plant, dt)
    ticks = 4000
    impulse = [model.output, model.step(1.0)] + [model.step(0.0) for _ in range(ticks - 2)]
    h = np.array(impulse)
    if plant.integrating:  # the integrator's impulse response does not decay: use its increments
        h = np.diff(h, prepend=0.0)
    omega = np.array([0.3, 1.0, 5.0, 20.0])
    z = np.exp(1j * omega * dt)
    transform = np.exp(-1j * np.outer(omega * dt, np.arange(ticks))) @ h
    if plant.integrating:
        transform = transform / (1.0 - 1.0 / z)
    np.testing.assert_allclose(model.frequency_response(omega), transform, rtol=1e-6)


def test_continuous_tf_with_pade_matches_the_exact_delay_at_low_frequency() -> None:
    tf = continuous_tf(H_X, pade_order=6)
    omega = np.array([0.5, 2.0, 8.0])
    got = np.array([complex(tf(1j * w)) for w in omega])
    exact = H_X.gain / (H_X.time_constant_s * 1j * omega + 1.0) * np.exp(-1j * omega * 0.1)
    np.testing.assert_allclose(got, exact, rtol=1e-9)
    assert control.dcgain(continuous_tf(H_X)) == pytest.approx(7.27)


def test_non_finite_input_counts_as_zero() -> None:
    plant = DiscretePlant(H_X, 0.05)
    for _ in range(5):
        plant.step(float("nan"))
        plant.step(float("inf"))
    assert plant.output == 0.0
