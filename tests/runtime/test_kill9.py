"""R10 (finding 7 of issue 11): `kill -9` of a `groundstation fly` process mid-path, against
a separate `python -m sim_bridge`. The vehicle's own failsafe must land it every time without
a collision (the follower left it room to stop), and the flight log stays readable up to its
last complete record, losing at most 100 ms. Trials are seeded; `GS_KILL9_TRIALS` sets how
many (the plan's 20 in CI; 2 by default, about a minute).
"""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import pytest

from groundstation.runtime.flight_log import read_flight_log
from tests.runtime.processes import end_all, final_score, start_emulator, start_fly
from tests.support.paths import CONFIGS

pytestmark = pytest.mark.realtime

TRIALS = int(os.environ.get("GS_KILL9_TRIALS", "2"))
SCENARIO = CONFIGS / "fig14_room.toml"


@pytest.mark.parametrize("seed", range(1, TRIALS + 1))
def test_kill_9_of_the_ground_station_lands_without_a_collision(tmp_path: Path,
                                                                seed: int) -> None:
    sim, gcs = start_emulator(SCENARIO, seed)
    fly = None
    try:
        fly = start_fly(gcs, SCENARIO, tmp_path / "flight")
        fly.wait_for_line("follow", 40.0)
        time.sleep(random.Random(seed).uniform(0.5, 8.0))  # somewhere along the path
        killed_unix_s = time.time()
        os.kill(fly.proc.pid, signal.SIGKILL)
        assert fly.finish(10.0) == -signal.SIGKILL
        assert sim.finish(60.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        end_all(fly, sim)
    score = final_score(sim)
    assert score["collisions"] == 0 and not score["crashed"], score["events"]
    # The ground station was killed in `follow` (below): the landing is the vehicle's own,
    # by its ground-station failsafe or its autopilot's own (an ArduPilot's on stick silence).
    assert score["phase"] == "landed" and any(e["kind"] == "landing" for e in score["events"])
    records = list(read_flight_log(tmp_path / "flight" / "flight.jsonl"))
    header, ticks = records[0], [r for r in records if r["kind"] == "tick"]
    assert header["kind"] == "header" and ticks and ticks[-1]["phase"] == "follow"
    lost_s = killed_unix_s - (header["unix_time_s"] + ticks[-1]["t_s"])
    print(f"seed {seed}: log lost {lost_s * 1000:.0f} ms before the kill; the vehicle's "
          f"failsafes {score['failsafes']}")
    assert lost_s <= 0.1
