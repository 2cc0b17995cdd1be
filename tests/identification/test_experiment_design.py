"""The experiment's schedule (flight/experiment.py) and design (identification/experiment.py):
what the core plays when, where it holds, how hard it may push."""

from __future__ import annotations

import pytest

from groundstation.control.plant import PlantParams
from groundstation.flight.experiment import AxisSignal, Experiment
from groundstation.identification.experiment import axis_signal, hold_point, safe_amplitude
from groundstation.scenario import load_scenario
from tests.support.paths import CONFIGS

PERIOD_S = 0.1


def test_the_schedule_holds_plays_each_axis_then_holds_and_ends() -> None:
    experiment = Experiment((1.0, 1.0), (AxisSignal("x", (0.1, -0.1)),
                                         AxisSignal("yaw", (0.2,))), PERIOD_S, settle_s=1.0)
    assert experiment.duration_s == pytest.approx(3 * 1.0 + 3 * PERIOD_S)
    assert experiment.at(0.5) == (-1, 0.0)
    assert experiment.at(1.0) == (0, 0.1) and experiment.at(1.15) == (0, -0.1)
    assert experiment.at(1.25) == (-1, 0.0)
    assert experiment.at(2.2) == (1, 0.2)
    assert experiment.at(2.5) == (-1, 0.0)
    assert experiment.at(3.35) is None


def test_the_hold_point_has_the_most_room_and_the_amplitude_fits_it() -> None:
    (x, y), clearance_m = hold_point(load_scenario(CONFIGS / "fig14_room.toml"))
    assert 0.8 < clearance_m < 0.9 and (x, y) == pytest.approx((0.85, 1.0))
    plant = PlantParams().x
    amplitude = safe_amplitude("x", plant, 0.5)
    assert amplitude * plant.gain * 1.0 == pytest.approx(0.5)  # a 1 s step drifts K a T


def test_the_signal_is_steps_then_prbs_of_its_amplitude() -> None:
    signal = axis_signal(0.05, 20.0, PERIOD_S, seed=1)
    assert len(signal) == 200 and max(map(abs, signal)) == pytest.approx(0.05)
    assert set(signal[:80]) == {0.0, 0.05, -0.05}  # two cycles of 1 s steps
    assert set(signal[80:]) == {0.05, -0.05}
