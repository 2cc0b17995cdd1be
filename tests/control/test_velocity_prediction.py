"""The velocity prediction of the x and y loops (`control.velocity_prediction`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.control.plant import PlantParams
from groundstation.control.velocity_prediction import VelocityPredictor

PERIOD_S = 1.0 / 15.0


def test_a_sample_of_now_is_used_as_it_is() -> None:
    predictor = VelocityPredictor(PlantParams(), PERIOD_S)
    for _ in range(10):
        predictor.sent(0.5, -0.5)
    measured = np.array([0.2, -0.1])
    assert predictor.predict(measured, 0.0).tolist() == measured.tolist()


def test_an_old_sample_follows_eq_1_under_the_acting_command() -> None:
    plant = PlantParams()
    predictor = VelocityPredictor(plant, PERIOD_S)
    for _ in range(10):  # the same command for longer than the delay: it acts throughout
        predictor.sent(0.05, -0.02)
    age_s = 0.1
    got = predictor.predict(np.array([0.1, 0.0]), age_s)
    for value, u, v0, axis in zip(got, (0.05, -0.02), (0.1, 0.0), (plant.x, plant.y),
                                  strict=True):
        decay = math.exp(-age_s / axis.time_constant_s)
        assert value == pytest.approx(axis.gain * u + (v0 - axis.gain * u) * decay)


def test_a_command_acts_only_after_the_plant_delay() -> None:
    plant = PlantParams()
    predictor = VelocityPredictor(plant, PERIOD_S)
    for _ in range(10):
        predictor.sent(0.0, 0.0)
    predictor.sent(1.0, 1.0)  # sent one tick ago: still inside the plant's dead time
    assert plant.x.delay_s > PERIOD_S
    measured = np.array([0.3, 0.3])
    got = predictor.predict(measured, PERIOD_S)
    decay = math.exp(-PERIOD_S / plant.x.time_constant_s)
    assert got == pytest.approx(measured * decay)  # braked by the zero command before it


def test_without_commands_or_with_an_unusable_age_the_sample_is_kept() -> None:
    predictor = VelocityPredictor(PlantParams(), PERIOD_S)
    measured = np.array([0.2, 0.1])
    assert predictor.predict(measured, 0.1).tolist() == measured.tolist()
    predictor.sent(0.5, 0.5)
    for age_s in (math.nan, -0.1, 5.0):
        assert predictor.predict(measured, age_s).tolist() == measured.tolist()
