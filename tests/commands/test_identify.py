"""`groundstation identify`: the table, the JSON, --out read back by --config, --png,
--structure, and a bad log's one-line error naming the axis."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from groundstation.cli import main
from groundstation.config import read_config
from groundstation.control.params import plant_params_from
from groundstation.control.plant import AXES, PlantParams
from groundstation.identification.log import read_excitation_log
from tests.identification.emulator_experiment import fly_experiment
from tests.support.paths import REPO_ROOT

X_LOG = REPO_ROOT / "tests/identification/data/x_axis.jsonl"  # the default plant, x only
KEYS = {"gain", "time_constant_s", "delay_s", "integrating", "fit_pct", "gain_ci95",
        "time_constant_s_ci95", "delay_s_ci95", "samples", "sample_period_s"}


@pytest.fixture(scope="module")
def full_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "experiment.jsonl"
    fly_experiment(path, PlantParams())
    return path


def test_the_sample_log_is_the_emulators(tmp_path: Path) -> None:
    """The committed log is what the emulator's experiment writes (bad-input tests use it).
    After a change to the emulator's physics or noise, write it again with
    `fly_experiment(X_LOG, PlantParams(), seed=1, axes=("x",))`."""
    fresh = tmp_path / "x.jsonl"
    fly_experiment(fresh, PlantParams(), seed=1, axes=("x",))
    kept, flown = read_excitation_log(X_LOG)["x"], read_excitation_log(fresh)["x"]
    for column in ("t_s", "input", "output"):
        assert np.allclose(getattr(kept, column), getattr(flown, column), atol=1e-9)


def test_json_has_the_keys_and_eq1(full_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["identify", str(full_log), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert list(got) == list(AXES)
    for axis, values in got.items():
        assert set(values) == KEYS
        true = PlantParams().axis(axis)
        assert values["integrating"] is true.integrating
        assert values["gain"] == pytest.approx(true.gain, rel=0.05)
        assert values["time_constant_s"] == pytest.approx(true.time_constant_s, rel=0.10)
        assert values["delay_s"] == pytest.approx(true.delay_s, abs=0.03)
        low, high = values["gain_ci95"]
        assert low < values["gain"] < high


def test_out_is_a_config_that_tune_reads(full_log: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "plant.toml"
    assert main(["identify", str(full_log), "--json", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err.startswith(f"wrote {out}")
    got = json.loads(captured.out)
    plant = plant_params_from(read_config(out), str(out))
    for axis in AXES:
        assert plant.axis(axis).gain == pytest.approx(got[axis]["gain"], rel=1e-5)
        assert plant.axis(axis).delay_s == pytest.approx(got[axis]["delay_s"], rel=1e-5)
        assert plant.axis(axis).integrating is got[axis]["integrating"]
    assert main(["tune", "--config", str(out)]) == 0


def test_table_and_png(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "fit.png"
    assert main(["identify", str(X_LOG), "--png", str(png)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:2] == ["axis", "structure"]
    row = lines[1].split()
    assert row[:2] == ["x", "first-order"]
    assert float(row[2]) == pytest.approx(7.27, rel=0.05)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_structure_changes_an_axis(full_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["identify", str(full_log), "--json", "--structure", "altitude=first-order"]
                ) == 0
    got = json.loads(capsys.readouterr().out)["altitude"]
    assert got["integrating"] is False
    # A slow lag stands in for the integrator (K / tau near 0.72 m/s per unit command) and
    # fits the held-out data worse than eq. (1)'s structure.
    assert got["gain"] / got["time_constant_s"] == pytest.approx(0.72, rel=0.1)
    assert main(["identify", str(full_log), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["altitude"]["fit_pct"] > got["fit_pct"] + 10
    assert main(["identify", str(X_LOG), "--structure", "x=quadratic"]) == 2
    assert "AXIS=KIND" in capsys.readouterr().err


@pytest.mark.parametrize(("shape", "says"), [
    (lambda axis, e: e[:100], "axis y: too short"),
    (lambda axis, e: np.clip(e * 30.0, -1.0, 1.0), "axis y: input saturated"),
    (lambda axis, e: e * 0.0, "axis y: no excitation"),
])
def test_a_bad_axis_is_one_line_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          shape: object, says: str) -> None:
    log = tmp_path / "bad.jsonl"
    fly_experiment(log, PlantParams(), axes=("x", "y"),
                   shape=lambda axis, e: shape(axis, e) if axis == "y" else e)  # type: ignore[operator]
    assert main(["identify", str(log)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
