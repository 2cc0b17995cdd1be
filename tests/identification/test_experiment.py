"""`groundstation experiment --fast` on the emulator (its sensor noise on, its `[sim.plant.*]`
the default plant), then `groundstation identify` on the excitation log it wrote: the plant
comes back through the link, the flight core and the telemetry, within the issue's bounds."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

from groundstation.cli import main
from groundstation.control.plant import PlantParams
from tests.support.paths import CONFIGS

NOISE = "".join(f"\n[sim.{sensor}_noise]\nenabled = true\n"
                for sensor in ("velocity", "altitude", "attitude"))


def _experiment(tmp_path: Path, *argv: str) -> tuple[int, Path]:
    scenario = tmp_path / "room.toml"
    scenario.write_text((CONFIGS / "fig14_room.toml").read_text() + NOISE)
    out = tmp_path / "experiment"
    code = main(["experiment", "--fast", "--scenario", str(scenario), "--out", str(out),
                 *argv])
    return code, out


@pytest.mark.realtime
def test_experiment_then_identify_recovers_the_default_plant(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out = _experiment(tmp_path, "--axes", "x,y")
    printed = capsys.readouterr().out
    assert code == 0 and "outcome: experiment_done, collisions: 0" in printed
    figure = cv2.imread(str(out / "excitation.png"))  # the commands and outputs drawn
    assert figure is not None and figure.std() > 10
    assert main(["identify", str(out / "excitation.jsonl"), "--json"]) == 0
    fits = json.loads(capsys.readouterr().out)
    true = PlantParams().x
    assert set(fits) == {"x", "y"}
    for axis in ("x", "y"):
        fit = fits[axis]
        assert fit["gain"] == pytest.approx(true.gain, rel=0.05), axis
        assert fit["time_constant_s"] == pytest.approx(true.time_constant_s, rel=0.10), axis
        assert fit["delay_s"] == pytest.approx(true.delay_s, abs=0.03), axis
    records = [json.loads(line) for line in (out / "flight.jsonl").read_text().splitlines()]
    excited = [r["details"]["axis"] for r in records
               if r["kind"] == "event" and r["event"] == "excitation" and not r["details"]["end"]]
    assert excited == ["x", "y"]


def test_a_room_without_space_is_refused_before_take_off(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A drone of 0.8 m radius: no point of fig14_room has room to drift around it."""
    config = tmp_path / "wide.toml"
    config.write_text("[control.follower]\nbody_radius_m = 0.8\n")
    out = tmp_path / "none"
    assert main(["experiment", "--fast", "--config", str(config), "--out", str(out)]) == 2
    assert "free around it to fly the experiment in" in capsys.readouterr().err
    assert not out.exists()
