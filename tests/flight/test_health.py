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


def _fly(true_plant: AxisPlant, noise_mps: float = 0.0, amplitude: float = 0.05
         ) -> list[HealthReport]:
    """Steps of `amplitude` on x for 12 s; the monitor's report after each sample."""
    monitor = HealthMonitor(SafetyParams(), MODEL, MODEL)
    plant = DiscretePlant(true_plant, PERIOD_S)
    rng = np.random.default_rng(3)
    velocity, reports = 0.0, []
    for k, u in enumerate(steps(180, 30, amplitude) if amplitude > 0 else np.zeros(180)):
        t_s = k * PERIOD_S
        monitor.velocity(t_s, velocity + noise_mps * rng.standard_normal(),
                         noise_mps * rng.standard_normal())
        reports.append(monitor.report())
        monitor.command(t_s, float(u), 0.0)
        velocity = plant.step(float(u))
    return reports


def test_the_model_itself_parts_from_nothing() -> None:
    reports = _fly(MODEL, amplitude=0.1)
    assert not any(r.mismatch for r in reports)
    judged = [r for r in reports if r.motion_rms_mps > 0]
    assert judged and max(r.error_rms_mps for r in judged) < 1e-6


def test_a_faster_plant_is_a_mismatch_within_a_step() -> None:
    # 0.1: the model predicts 0.73 m/s at the end of a step, the plant gives 1.4 m/s; at
    # 0.05 the errors stay under the 0.1 m/s floor (a slow drift, no danger)
    reports = _fly(FASTER, amplitude=0.1)
    first = next(k for k, r in enumerate(reports) if r.mismatch)
    assert first * PERIOD_S < 4.5  # the first step: from 2 s to 4 s
    assert reports[first].error_rms_mps > SafetyParams().model_error_mps


@pytest.mark.parametrize("plant", [MODEL, FASTER])
def test_a_hover_in_sensor_noise_is_no_mismatch(plant: AxisPlant) -> None:
    """No commands, the flow's noise (0.03 m/s): the errors stay under the floor."""
    assert not any(r.mismatch for r in _fly(plant, noise_mps=0.03, amplitude=0.0))


def test_no_judgement_before_a_whole_window() -> None:
    monitor = HealthMonitor(SafetyParams(), MODEL, MODEL)
    monitor.command(0.0, 0.5, 0.5)
    monitor.velocity(0.5, 9.0, 9.0)
    assert monitor.report() == HealthReport(0.0, 0.0, 1.0, mismatch=False)
