"""The health monitor alone (groundstation/flight/health.py): eq. (1)'s velocity plant, exact
at the samples (`DiscretePlant`), driven by a step test; the monitor is told the commands and
the velocities as the flight core tells it."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.control.plant import AxisPlant, DiscretePlant, PlantParams
from groundstation.flight.health import HealthMonitor, HealthReport
from groundstation.flight.safety import SafetyParams
from groundstation.identification.excitation import steps

PERIOD_S = 1.0 / 15.0
MODEL = PlantParams().x
FASTER = AxisPlant(14.0, 1.5, 0.255, integrating=False)  # the gain-14 plant


def _fly(true_plant: AxisPlant, noise_mps: float = 0.0, amplitude: float = 0.05,
         lost: frozenset[int] = frozenset()) -> list[HealthReport]:
    """Steps of `amplitude` on x for 12 s; the monitor's report after each sample. The
    commands of the ticks in `lost` never reach the plant (it flies the one before)."""
    monitor = HealthMonitor(SafetyParams(), MODEL, MODEL)
    plant = DiscretePlant(true_plant, PERIOD_S)
    rng = np.random.default_rng(3)
    velocity, reports, received = 0.0, [], 0.0
    for k, u in enumerate(steps(180, 30, amplitude) if amplitude > 0 else np.zeros(180)):
        t_s = k * PERIOD_S
        monitor.velocity(t_s, velocity + noise_mps * rng.standard_normal(),
                         noise_mps * rng.standard_normal())
        reports.append(monitor.report())
        monitor.command(t_s, float(u), 0.0)
        received = received if k in lost else float(u)
        velocity = plant.step(received)
    return reports


def test_the_model_itself_parts_from_nothing() -> None:
    reports = _fly(MODEL, amplitude=0.1)
    assert not any(r.mismatch for r in reports)
    judged = [r for r in reports if r.motion_rms_mps > 0]
    assert judged and max(r.error_rms_mps for r in judged) < 1e-6


def test_a_faster_plant_is_a_mismatch_within_a_step() -> None:
    # 0.3: the model predicts 2.2 m/s at the end of a step, the plant gives 4.2 m/s; at
    # 0.2 what the model leaves unexplained stays under the 0.25 m/s floor (0.24 m/s)
    reports = _fly(FASTER, amplitude=0.3)
    first = next(k for k, r in enumerate(reports) if r.mismatch)
    # the first step is from 2 s to 4 s; past the limits from its end, for `model_persist_s`
    assert first * PERIOD_S < 4.5
    assert reports[first].unexplained_rms_mps > SafetyParams().model_error_mps


def test_a_burst_past_the_limits_is_no_mismatch_until_it_persists() -> None:
    reports = _fly(FASTER, amplitude=0.3)
    first = next(k for k, r in enumerate(reports) if r.mismatch)
    params = SafetyParams()
    past = [k for k, r in enumerate(reports[:first])
            if r.unexplained_rms_mps > params.model_error_mps
            and r.unexplained_rms_mps > params.model_error_ratio * r.motion_rms_mps]
    assert past and (first - past[0]) * PERIOD_S >= params.model_persist_s


def test_a_plant_that_answers_more_than_the_model_is_a_mismatch() -> None:
    """The same lag and dead time, twice the gain: the error has the model's shape, and a
    response gain above 1 is not scaled away."""
    stronger = AxisPlant(2 * MODEL.gain, MODEL.time_constant_s, MODEL.delay_s,
                         integrating=False)
    reports = _fly(stronger, amplitude=0.3)
    assert any(r.mismatch for r in reports)
    assert max(r.response_gain for r in reports) > 1.5


def test_commands_lost_in_bursts_are_no_mismatch() -> None:
    """The model's plant, each step's first 6 commands (0.4 s) lost: the drone makes less of
    the predicted change, late (a response gain below 1), which the scaling takes off the
    error; with the faster plant's steps above, no mismatch."""
    edges = range(30, 180, 30)
    lost = frozenset(k for edge in edges for k in range(edge, edge + 6))
    reports = _fly(MODEL, amplitude=0.2, lost=lost)
    assert not any(r.mismatch for r in reports)
    worst = max(reports, key=lambda r: r.error_rms_mps)
    assert worst.unexplained_rms_mps < 0.85 * worst.error_rms_mps
    assert min(r.response_gain for r in reports if r.motion_rms_mps > 0) < 0.5


@pytest.mark.parametrize("plant", [MODEL, FASTER])
def test_a_hover_in_sensor_noise_is_no_mismatch(plant: AxisPlant) -> None:
    """No commands, the flow's noise (0.03 m/s): the errors stay under the floor."""
    assert not any(r.mismatch for r in _fly(plant, noise_mps=0.03, amplitude=0.0))


def test_no_judgement_before_a_whole_window() -> None:
    monitor = HealthMonitor(SafetyParams(), MODEL, MODEL)
    monitor.command(0.0, 0.5, 0.5)
    monitor.velocity(0.5, 9.0, 9.0)
    assert monitor.report() == HealthReport(0.0, 0.0, 1.0, 0.0, mismatch=False)
