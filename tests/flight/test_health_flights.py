"""The health monitor, on by default, in whole flights (`groundstation fly --fast`, the
emulator's `[sim.plant.*]` the true plant): the issue's gain-14 plant ends in a hover and a
landing before it hits anything; the default plant on every shipped room that flies, in
the flow sensor's noise too, and a slower, weaker plant, raise no false alarm (a lossy link
raises none either: tests/runtime/test_lossy_mission.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundstation.cli import main
from tests.support.paths import CONFIGS


def _plant(gain: float, time_constant_s: float, delay_s: float) -> str:
    return "".join(f"\n[sim.plant.{axis}]\ngain = {gain}\ntime_constant_s = {time_constant_s}"
                   f"\ndelay_s = {delay_s}\nintegrating = false\n" for axis in ("x", "y"))


FASTER = _plant(14.0, 1.5, 0.255)  # the issue's: a geofence breach after collisions
SLOWER = _plant(3.5, 0.6, 0.18)  # the changed plant
NOISY = "\n[sim.velocity_noise]\nenabled = true\n"  # the flow's 0.03 m/s
# The one-drone rooms (a fleet's room logs per vehicle; each vehicle's core is the same)
ROOMS = sorted(p.stem for p in CONFIGS.glob("*.toml")
               if p.stem != "default" and "[[vehicles]]" not in p.read_text())


Record = dict[str, object]


def _fly(tmp_path: Path, room: str, plant: str, *seed: str) -> tuple[Record, list[Record]]:
    scenario = tmp_path / f"{room}.toml"
    scenario.write_text((CONFIGS / f"{room}.toml").read_text() + plant)
    out = tmp_path / "flight"
    assert main(["fly", "--fast", "--no-zenoh", "--json", "--scenario", str(scenario),
                 "--out", str(out), *seed]) == 0
    records = [json.loads(line) for line in (out / "flight.jsonl").read_text().splitlines()]
    summary = next(r for r in records if r["kind"] == "summary")
    events = [r for r in records if r["kind"] == "event" and r["event"] == "model_mismatch"]
    return summary, events


@pytest.mark.parametrize("room", ["fig14_room", "doorway"])
def test_the_gain_14_plant_hovers_and_lands_before_it_hits_anything(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], room: str) -> None:
    summary, events = _fly(tmp_path, room, FASTER)
    assert summary["outcome"] == "model_mismatch" and summary["collisions"] == 0
    assert len(events) == 1
    details = events[0]["details"]
    assert isinstance(details, dict) and details["phase"] == "follow"


@pytest.mark.realtime
@pytest.mark.parametrize("plant", [pytest.param("", id="default"),
                                   pytest.param(SLOWER, id="gain-3.5")])
@pytest.mark.parametrize("room", ROOMS)
def test_no_false_alarm(tmp_path: Path, capsys: pytest.CaptureFixture[str], room: str,
                        plant: str) -> None:
    summary, events = _fly(tmp_path, room, plant)
    assert events == [] and summary["outcome"] != "model_mismatch"
    assert summary["collisions"] == 0


@pytest.mark.realtime
@pytest.mark.parametrize("seed", ["1", "2", "3"])
def test_no_false_alarm_in_sensor_noise(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        seed: str) -> None:
    summary, events = _fly(tmp_path, "fig14_room", NOISY, "--seed", seed)
    assert events == [] and summary["outcome"] == "reached"
