"""R17 with real processes (finding 5 of issue 11): `python -m sim_bridge` frozen by SIGSTOP
for 3 s, 4 s into path following, then SIGCONT, while `groundstation fly` flies it over UDP.

The ground station's inputs stop (telemetry, frames, ranges), so it holds, then hovers; once
the estimate is fresh again it holds where the drone is and either re-plans from there or
lands. Flown by the emulator's own `generic` vehicle (its stick failsafe hovers, its
ground-station failsafe waits 5 s: the ground station decides) and by its ArduPilot (whose
own failsafe lands it after the silence: the ground station follows it down).
Nothing moves the drone meanwhile: from the resume until that decision every command
it sends is a hover or a hold at the current pose, never the old path's or the old command,
and the emulator's truth counts no collision. (tests/runtime/test_failsafe_recovery.py is
the same gap in lockstep.)
"""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path

import pytest

from groundstation.runtime.flight_log import read_flight_log
from tests.runtime.processes import end_all, final_score, start_emulator, start_fly
from tests.support.paths import CONFIGS

pytestmark = pytest.mark.realtime

SCENARIO = CONFIGS / "fig14_room.toml"
INTO_FOLLOW_S = 4.0
FROZEN_S = 3.0
HOLD_COMMAND_MAX = 0.1  # |forward| + |left| of a hover or a position hold where it is


@pytest.mark.parametrize("autopilot", ["generic", "ardupilot"])
def test_a_frozen_emulator_is_held_then_re_planned_for_never_flown_on(tmp_path: Path,
                                                                      autopilot: str) -> None:
    scenario = tmp_path / "room.toml"
    scenario.write_text(SCENARIO.read_text() + f'\n[sim.mavlink]\nautopilot = "{autopilot}"\n')
    sim, gcs = start_emulator(scenario, seed=1)
    fly = None
    out = tmp_path / "flight"
    try:
        fly = start_fly(gcs, scenario, out)
        fly.wait_for_line("follow", 40.0)
        time.sleep(INTO_FOLLOW_S)
        os.kill(sim.proc.pid, signal.SIGSTOP)
        stopped_unix_s = time.time()
        time.sleep(FROZEN_S)
        os.kill(sim.proc.pid, signal.SIGCONT)
        resumed_unix_s = time.time()
        fly.finish(120.0)
        assert sim.finish(60.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        if sim.proc.poll() is None:
            os.kill(sim.proc.pid, signal.SIGCONT)
        end_all(fly, sim)
    records = list(read_flight_log(out / "flight.jsonl"))
    header = records[0]
    stopped_s = stopped_unix_s - header["unix_time_s"]
    resumed_s = resumed_unix_s - header["unix_time_s"]
    ticks = [r for r in records if r["kind"] == "tick"]
    events = [r for r in records if r["kind"] == "event" and r["t_s"] >= stopped_s]
    decided = next(e for e in events if e["event"] == "replan" or e["message"].startswith(
        ("recovered", "landing")) or (e["event"] == "phase" and "landing" in e["message"]))
    after_decision = next((r for r in records if r["kind"] == "path" and r["t_s"] >= resumed_s
                           and r["reason"] == "recover"), None)
    until_s = after_decision["t_s"] if after_decision is not None else math.inf
    window = [t for t in ticks if resumed_s <= t["t_s"] < until_s and t["command"] is not None
              and t["phase"] != "landing"]
    worst = max((abs(t["command"][0]) + abs(t["command"][1]) for t in window), default=0.0)
    failsafes = [e["message"] for e in events if e["event"] == "failsafe"]
    score = final_score(sim)
    new_path = f"at {until_s:.2f} s" if after_decision is not None else "none (landed)"
    print(f"R17 ({autopilot}): frozen {stopped_s:.2f}-{resumed_s:.2f} s; failsafes "
          f"{failsafes[:5]}; first decision at {decided['t_s']:.2f} s ({decided['message']}); "
          f"new path {new_path}; largest horizontal command from the resume to the decision "
          f"{worst:.3f}; emulator: "
          f"collisions {score['collisions']}, reached {score['reached_goal']}")
    assert failsafes[0].startswith("hold") and any(m.startswith("hover") for m in failsafes)
    assert any(m.startswith("recovered") for m in failsafes) or any(
        e["event"] == "phase" and "landing" in e["message"] for e in events)
    assert window and worst < HOLD_COMMAND_MAX  # no motion on the old path or command
    if after_decision is not None:
        held = next(e for e in events if e["message"].startswith("recovered"))
        start = after_decision["waypoints"][0]
        assert math.dist(start, (held["details"]["x_m"], held["details"]["y_m"])) < 0.05
    assert score["collisions"] == 0 and not score["crashed"] and score["phase"] == "landed"
