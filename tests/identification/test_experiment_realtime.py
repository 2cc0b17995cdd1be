"""`groundstation experiment --link mavlink+udp://...` against `python -m sim_bridge` in real
time on loopback (its `[sim.plant.*]` the default plant), x and y for a short excitation,
then `groundstation identify`: the plant comes back through real UDP, real MAVLink frames
and the emulator's own clock.

The gain and the time constant come back within looser bounds than in lockstep, for the
shorter excitation (the first axis excited carries the take-off's last drift: with 14-16 s
per axis it came back 12-15 % high in gain, with 20 s 3 %). The dead time comes back longer than
eq. (1)'s 0.1 s: the log stamps a command when it is sent and a sample when it is received,
and in between the link holds each back: a sample waits up to a loop period (67 ms) for the
tick that logs it, merges the older of two 30 Hz messages (up to 33 ms), and a command is
flown from the vehicle's next step, two processes sharing a loaded machine. Four runs
measured 76-138 ms of it; the bound allows three loop periods.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.control.plant import PlantParams
from tests.runtime.processes import start_emulator
from tests.support.paths import CONFIGS

pytestmark = pytest.mark.realtime

DURATION_S = 20  # per axis: about 70 s of wall time for both, take-off and landing with it
AMPLITUDE = 0.1  # above the default 0.06: a short excitation needs it over the disturbances
LOOP_PERIOD_S = 1.0 / 15.0
LINK_DELAY_MAX_S = 3 * LOOP_PERIOD_S


def test_experiment_over_mavlink_then_identify_recovers_the_plant(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sim, gcs_port = start_emulator(CONFIGS / "fig14_room.toml", seed=0)
    out = tmp_path / "experiment"
    try:
        code = main(["experiment", "--link", f"mavlink+udp://127.0.0.1:{gcs_port}",
                     "--axes", "x,y", "--duration-s", str(DURATION_S),
                     "--amplitude", f"x={AMPLITUDE}", "--amplitude", f"y={AMPLITUDE}",
                     "--out", str(out)])
    finally:
        sim.proc.terminate()
        sim.finish(10.0)
    flown = capsys.readouterr()  # what the experiment printed, apart from identify's JSON
    assert code == 0, flown.out[-2000:] + flown.err[-2000:]
    assert main(["identify", str(out / "excitation.jsonl"), "--json"]) == 0
    true = PlantParams().x
    off = {axis: (fit["gain"] / true.gain - 1.0, fit["time_constant_s"] / true.time_constant_s
                  - 1.0, fit["delay_s"] - true.delay_s)
           for axis, fit in json.loads(capsys.readouterr().out).items()}
    print(f"off the true plant (gain, time constant, delay s): {off}")
    assert set(off) == {"x", "y"}
    for gain, time_constant, added_delay_s in off.values():
        assert abs(gain) <= 0.10 and abs(time_constant) <= 0.15
        assert 0.0 <= added_delay_s <= LINK_DELAY_MAX_S
