"""R10 (finding 7 of issue 11): `kill -9` of a `groundstation fly` process mid-path, against
a separate `python -m sim_bridge`. The vehicle's own failsafe must land it every time without
a collision (the follower left it room to stop), and the flight log stays readable up to its
last complete record. Trials are seeded; `GS_KILL9_TRIALS` sets how many (the plan's 20 in
CI; 2 by default, about a minute).
"""

from __future__ import annotations

import json
import os
import random
import signal
import sys
import time
from pathlib import Path

import pytest

from groundstation.runtime.flight_log import read_flight_log
from tests.runtime.processes import Process
from tests.support.paths import CONFIGS, REPO_ROOT
from tests.support.ports import free_tcp_port, free_udp_port

pytestmark = pytest.mark.realtime

TRIALS = int(os.environ.get("GS_KILL9_TRIALS", "2"))
SCENARIO = CONFIGS / "fig14_room.toml"


@pytest.mark.parametrize("seed", range(1, TRIALS + 1))
def test_kill_9_of_the_ground_station_lands_without_a_collision(tmp_path: Path,
                                                                seed: int) -> None:
    vehicle, gcs, camera = free_udp_port(), free_udp_port(), free_tcp_port()
    sim = Process([sys.executable, "-m", "sim_bridge", "--scenario", str(SCENARIO), "--seed",
                   str(seed), "--mavlink-port", str(vehicle), "--camera-port", str(camera),
                   "--mavlink-gcs", f"127.0.0.1:{gcs}"], REPO_ROOT)
    fly = None
    try:
        sim.wait_for_line("sim_bridge: clock: real time", 20.0)
        fly = Process([sys.executable, "-m", "groundstation.cli", "fly", "--link",
                       f"mavlink+udp://127.0.0.1:{gcs}", "--scenario", str(SCENARIO),
                       "--out", str(tmp_path / "flight")], REPO_ROOT)
        fly.wait_for_line("follow", 40.0)
        time.sleep(random.Random(seed).uniform(0.5, 8.0))  # somewhere along the path
        killed_unix_s = time.time()
        os.kill(fly.proc.pid, signal.SIGKILL)
        assert fly.finish(10.0) == -signal.SIGKILL
        assert sim.finish(60.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        for process in (fly, sim):
            if process is not None:
                if process.proc.poll() is None:
                    process.proc.kill()
                process.finish(5.0)
    score = json.loads(sim.stdout[-1])
    assert score["collisions"] == 0 and not score["crashed"], score["events"]
    assert score["phase"] == "landed" and score["failsafes"]["gcs_lost"] >= 1
    records = list(read_flight_log(tmp_path / "flight" / "flight.jsonl"))
    header, ticks = records[0], [r for r in records if r["kind"] == "tick"]
    assert header["kind"] == "header" and ticks and ticks[-1]["phase"] == "follow"
    lost_s = killed_unix_s - (header["unix_time_s"] + ticks[-1]["t_s"])
    print(f"seed {seed}: log lost {lost_s * 1000:.0f} ms before the kill")
    assert lost_s <= 0.2
