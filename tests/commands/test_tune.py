"""`groundstation tune`: the table, the JSON, the figure, --config, and its errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.control.params import ControlParams
from groundstation.control.plant import PlantParams
from groundstation.control.tuning import analyse

KEYS = {"phase_margin_deg", "gain_margin", "gain_margin_db", "crossover_rad_s", "rise_time_s",
        "overshoot_pct", "settling_time_s"}


def test_json_is_keyed_by_axis_with_the_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tune", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert list(got) == ["x", "y", "altitude", "yaw"]
    expected = analyse(ControlParams(), PlantParams())
    for axis, values in got.items():
        assert set(values) == KEYS
        for key in KEYS:
            assert values[key] == pytest.approx(getattr(expected[axis], key))


def test_table_names_every_axis(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tune"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "PM [deg]" in lines[1]
    rows = {line.split()[0]: line.split()[1:] for line in lines[2:]}
    assert list(rows) == ["x", "y", "altitude", "yaw"]
    assert float(rows["yaw"][0]) == pytest.approx(62.4, abs=0.1)  # its phase margin


@pytest.mark.realtime
def test_png_is_drawn(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "tune.png"
    assert main(["tune", "--png", str(png)]) == 0
    capsys.readouterr()
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert (width, height) == (1600, 1000)


def test_config_overrides_the_gains(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "mine.toml"
    config.write_text("[control.pd_yaw]\ngain = 2.0\n[plant.x]\ndelay_s = 0.2\n")
    assert main(["tune", "--json", "--config", str(config)]) == 0
    got = json.loads(capsys.readouterr().out)
    default = analyse(ControlParams(), PlantParams())
    assert got["yaw"]["crossover_rad_s"] > 1.8 * default["yaw"].crossover_rad_s
    assert got["x"]["phase_margin_deg"] < default["x"].phase_margin_deg - 10.0
    assert got["y"]["phase_margin_deg"] == pytest.approx(default["y"].phase_margin_deg)


def test_bad_config_is_one_line_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text("[control.pd_x]\ngain = -0.45\n")
    assert main(["tune", "--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("groundstation tune: error: ")
    assert "bad.toml: [control.pd_x] gain: must not be negative" in err
    assert main(["tune", "--config", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml: cannot read" in capsys.readouterr().err


@pytest.mark.realtime
def test_unwritable_png_is_an_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "no-such-dir" / "tune.png"
    assert main(["tune", "--png", str(target)]) == 2
    assert "cannot write the figure" in capsys.readouterr().err


def test_a_measured_latency_costs_the_phase_it_should(capsys: pytest.CaptureFixture[str]) -> None:
    """Added dead time leaves |L| and so the crossover alone, and lowers the phase margin by
    exactly omega_c x latency."""
    assert main(["tune", "--json"]) == 0
    before = json.loads(capsys.readouterr().out)
    assert main(["tune", "--json", "--latency-ms", "34"]) == 0
    after = json.loads(capsys.readouterr().out)
    for axis in ("x", "y", "altitude"):
        crossover = before[axis]["crossover_rad_s"]
        assert after[axis]["crossover_rad_s"] == pytest.approx(crossover, rel=1e-6)
        lost_deg = before[axis]["phase_margin_deg"] - after[axis]["phase_margin_deg"]
        assert lost_deg == pytest.approx(math.degrees(crossover * 0.034), abs=0.05)
