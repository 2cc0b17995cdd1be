"""Identification on the emulator's own physics: the true plant is its `[sim.plant.*]`.

The experiment (tests/identification/emulator_experiment.py) flies `SimDrone` with its
sensor noise, in lockstep, each axis's PRBS on top of a gentle hold; the log it writes is
fitted here. Issue 15's bounds: the gain within 5 %, the time constant within 10 %, the dead
time within 0.03 s.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from groundstation.control.plant import AXES, Axis, AxisPlant, DiscretePlant, PlantParams
from groundstation.errors import InputError
from groundstation.identification.fit import AxisFit, fit_axis, nrmse_fit_pct, simulate
from groundstation.identification.log import AxisRecord, read_excitation_log
from tests.identification.emulator_experiment import fly_experiment

CHANGED = AxisPlant(3.5, 0.6, 0.18, integrating=False)
GAIN_14 = AxisPlant(14.0, 1.5, 0.255, integrating=False)  # the plant that breaches with eq. (8)


def _identify(tmp_path: Path, plant: PlantParams, axes: tuple[Axis, ...] = AXES
              ) -> dict[Axis, AxisFit]:
    drone = fly_experiment(tmp_path / "log.jsonl", plant, axes=axes)
    assert not drone.truth.collisions, "the experiment stays clear of the walls"
    records = read_excitation_log(tmp_path / "log.jsonl")
    return {axis: fit_axis(r, axis in ("altitude", "yaw")) for axis, r in records.items()}


def _assert_recovered(fit: AxisFit, true: AxisPlant) -> None:
    got = fit.plant
    assert got.integrating == true.integrating
    assert got.gain == pytest.approx(true.gain, rel=0.05)
    assert got.time_constant_s == pytest.approx(true.time_constant_s, rel=0.10)
    assert got.delay_s == pytest.approx(true.delay_s, abs=0.03)


@pytest.fixture(scope="module")
def default_fits(tmp_path_factory: pytest.TempPathFactory) -> dict[Axis, AxisFit]:
    return _identify(tmp_path_factory.mktemp("default"), PlantParams())


@pytest.mark.parametrize("axis", AXES)
def test_the_default_plant_is_recovered(default_fits: dict[Axis, AxisFit], axis: Axis) -> None:
    fit = default_fits[axis]
    _assert_recovered(fit, PlantParams().axis(axis))
    # The 95 % intervals hold the truth, and the model predicts the held-out data well above
    # what the sensor noise leaves (about 70 % on x and y at 3 cm/s of flow noise).
    true = PlantParams().axis(axis)
    for (low, high), value in ((fit.gain_ci95, true.gain),
                               (fit.time_constant_s_ci95, true.time_constant_s),
                               (fit.delay_s_ci95, true.delay_s)):
        assert low <= value <= high
    assert fit.fit_pct > 65.0


def test_a_changed_plant_is_recovered(tmp_path: Path) -> None:
    fits = _identify(tmp_path, PlantParams(x=CHANGED, y=CHANGED), axes=("x", "y"))
    _assert_recovered(fits["x"], CHANGED)
    _assert_recovered(fits["y"], CHANGED)


def test_the_gain_14_plant_is_recovered(tmp_path: Path) -> None:
    fits = _identify(tmp_path, PlantParams(x=GAIN_14, y=GAIN_14), axes=("x",))
    _assert_recovered(fits["x"], GAIN_14)


@pytest.mark.parametrize("plant", [AxisPlant(7.27, 1.05, 0.1, False),
                                   AxisPlant(0.72, 0.23, 0.13, True),
                                   AxisPlant(2.94, 0.031, 0.1, True)])
@pytest.mark.parametrize("period", [1 / 15, 0.005])
def test_simulate_is_discrete_plant_stepped(plant: AxisPlant, period: float) -> None:
    commands = np.random.default_rng(7).normal(0.0, 0.1, 400)
    model = DiscretePlant(plant, period)
    stepped = 0.4 + np.array([0.0] + [model.step(u) for u in commands[:-1]])
    assert np.allclose(simulate(plant, period, commands, start=0.4), stepped, atol=1e-12)


def test_nrmse_fit() -> None:
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse_fit_pct(y, y) == 100.0
    assert nrmse_fit_pct(y, np.full(4, 1.5)) == pytest.approx(0.0)


def _record(axis: Axis, seconds: float, commands: np.ndarray | None = None) -> AxisRecord:
    period = 1.0 / 15.0
    n = round(seconds / period)
    u = commands if commands is not None else 0.05 * np.sign(np.sin(np.arange(n) * 0.7))
    y = simulate(PlantParams().axis(axis), period, u)
    return AxisRecord(axis, period, np.arange(n) * period, u, y)


def test_too_short_names_the_axis() -> None:
    with pytest.raises(InputError, match="axis y: too short"):
        fit_axis(_record("y", 6.0), integrating=False)


def test_saturated_names_the_axis() -> None:
    n = 300
    u = np.clip(2.0 * np.sign(np.sin(np.arange(n) * 0.7)), -1.0, 1.0)
    with pytest.raises(InputError, match="axis altitude: input saturated"):
        fit_axis(_record("altitude", n / 15.0, u), integrating=True)


def test_no_excitation_names_the_axis() -> None:
    with pytest.raises(InputError, match="axis yaw: no excitation"):
        fit_axis(_record("yaw", 20.0, np.zeros(300)), integrating=True)
    empty = dataclasses.replace(_record("x", 20.0), t_s=np.zeros(0), input=np.zeros(0),
                                output=np.zeros(0))
    with pytest.raises(InputError, match="axis x: no samples"):
        fit_axis(empty, integrating=False)


def test_gaps_name_the_axis() -> None:
    record = _record("x", 20.0)
    record = dataclasses.replace(record, t_s=record.t_s * 2.0)
    with pytest.raises(InputError, match="axis x: samples not in time order"):
        fit_axis(record, integrating=False)


def test_an_output_the_command_does_not_move_is_no_fit() -> None:
    record = _record("x", 20.0)
    flipped = dataclasses.replace(record, output=-record.output)
    with pytest.raises(InputError, match=r"axis x: the fitted gain .* not clearly positive"):
        fit_axis(flipped, integrating=False)
    noise = np.random.default_rng(3).normal(0.0, 0.03, record.output.size)
    with pytest.raises(InputError, match=r"axis x: the fitted gain .* not clearly positive"):
        fit_axis(dataclasses.replace(record, output=noise), integrating=False)
    with pytest.raises(InputError, match="axis x: the output never changes"):
        fit_axis(dataclasses.replace(record, output=np.full(record.output.size, 0.2)),
                 integrating=False)
