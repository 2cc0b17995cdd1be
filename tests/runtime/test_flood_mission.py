"""R16's mission (finding 8 of issue 11): a real-time flight over UDP while another process
floods the command keys, 1,000 valid goals and 1,000 invalid commands a second for 10 s
(tests/bus/command_flood.py).

Before, such a flood starved the loop (ticks 352 ms late, stale telemetry, `no_path`
although the emulator had reached the goal). Now every query is answered (accepted, refused
or rate limited), the accepted goals are flown, and the mission reaches the operator's goal
without a collision. How late the ticks run under the flood is a timing figure:
bench/bench_command_flood.py measures it against the same flight without one.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.summary import summarize
from tests.bus.test_schema import GOAL
from tests.runtime.processes import end_all, final_score, start_emulator, start_fly
from tests.support.paths import CONFIGS, REPO_ROOT
from tests.support.ports import free_tcp_port

pytestmark = pytest.mark.realtime

SCENARIO = CONFIGS / "fig14_room.toml"
FLOOD_S, PER_SECOND = 10.0, 1000


def flood(port: int, seconds: float, per_second: int) -> dict[str, object]:
    """Run tests/bus/command_flood.py against the zenoh endpoint on `port`; its report."""
    done = subprocess.run(
        [sys.executable, "-m", "tests.bus.command_flood", "--port", str(port), "--seconds",
         str(seconds), "--per-second", str(per_second)], cwd=REPO_ROOT, capture_output=True,
        text=True, timeout=seconds + 60.0, check=True)
    return dict(json.loads(done.stdout))


def test_a_flight_under_a_command_flood_reaches_the_operator_s_goal(tmp_path: Path) -> None:
    port = free_tcp_port()
    sim, gcs = start_emulator(SCENARIO, seed=1)
    fly = None
    out = tmp_path / "flight"
    try:
        fly = start_fly(gcs, SCENARIO, out, zenoh_listen=f"tcp/127.0.0.1:{port}")
        fly.wait_for_line("follow", 40.0)
        report = flood(port, FLOOD_S, PER_SECOND)
        fly.finish(120.0)
        assert sim.finish(60.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        end_all(fly, sim)
    records = list(read_flight_log(out / "flight.jsonl"))
    summary = summarize(records, log="", plot=None)
    ticks = [r for r in records if r["kind"] == "tick"]
    end = next(r for r in reversed(records) if r["kind"] == "end")
    outcomes = report["outcomes"]
    assert isinstance(outcomes, dict)
    goal = json.loads(GOAL)
    landed_at = next(t["estimate"] for t in reversed(ticks) if t["estimate"] is not None)
    score = final_score(sim)
    print(f"R16 mission: {report['sent']} queries in {report['duration_s']:.2f} s, "
          f"{sum(outcomes.values())} answered {outcomes}; outcome {summary['outcome']}, "
          f"goal {ticks[-1]['goal']}, landed at ({landed_at['x_m']:.2f}, "
          f"{landed_at['y_m']:.2f}), bus counters "
          f"{ {k: v for k, v in end['counters'].items() if k.startswith('bus_commands')} }, "
          f"collisions {score['collisions']}")
    assert report["sent"] == 2 * FLOOD_S * PER_SECOND == report["finished"]
    assert sum(outcomes.values()) == report["sent"]  # every query answered
    assert outcomes["accepted"] > 0 and end["counters"]["bus_commands_accepted"] == (
        outcomes["accepted"])
    assert summary["outcome"] == "reached" and summary["reached"]
    assert ticks[-1]["goal"] == [goal["x_m"], goal["y_m"]]  # the operator's goal, flown
    assert math.dist((landed_at["x_m"], landed_at["y_m"]), (goal["x_m"], goal["y_m"])) < 0.15
    assert score["collisions"] == 0 and not score["crashed"] and score["phase"] == "landed"
