"""End to end: `python -m sim_bridge --protocol ardrone` and `groundstation fly --link ardrone://`.

Two processes, as a lab runs them: the emulator on free ports (printed), the ground station
flying the default scenario (configs/fig14_room.toml, an unknown obstacle on the route) to the
goal in real time. Checked on the emulator's truth: the goal reached, no collision, and the
true path error RMS (the emulator's truth, received on zenoh, against the path in force in
the ground station's flight log) under 0.08 m; the ground station's state flows on zenoh;
flight.mcap has the link's raw traffic (AT, navdata, PaVE headers) as the link counted it.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.mcap_log import ARDRONE_TOPICS
from groundstation.runtime.summary import true_path_errors
from sim_bridge.truth_publisher import open_session
from tests.sim_bridge.ardrone_emulator import FIG14
from tests.support.paths import REPO_ROOT
from tests.support.ports import free_tcp_port

pytestmark = pytest.mark.realtime

PORTS = re.compile(r"ardrone: AT udp [\d.]+:(\d+), navdata udp [\d.]+:(\d+), "
                   r"video tcp [\d.]+:(\d+)")
FLIGHT_TIMEOUT_S = 120.0


class Recorder:
    """Every sample on a zenoh key, with the wall-clock time it arrived."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, dict[str, Any]]] = []
        self._lock = threading.Lock()

    def __call__(self, sample: Any) -> None:
        with self._lock:
            self.samples.append((time.time(), json.loads(sample.payload.to_bytes())))


def emulator_ports(process: subprocess.Popen[str]) -> tuple[int, int, int]:
    assert process.stdout is not None
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        if match := PORTS.search(line):
            at, navdata, video = (int(g) for g in match.groups())
            return at, navdata, video
    process.wait(timeout=10.0)
    error = process.stderr.read() if process.stderr is not None else ""
    raise AssertionError(f"the emulator printed no ports (exit {process.returncode}): {error}")


def test_groundstation_flies_the_default_scenario_over_the_ardrone_protocol(
        tmp_path: Path) -> None:
    truth_endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    state_endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    session: Any = None
    with subprocess.Popen(
        [sys.executable, "-m", "sim_bridge", "--protocol", "ardrone", "--scenario", str(FIG14),
         "--ardrone-port-base", "0", "--camera-port", "0", "--zenoh-listen", truth_endpoint],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    ) as emulator:
        try:
            at, navdata, video = emulator_ports(emulator)
            session = open_session([], [truth_endpoint, state_endpoint])
            truth, state = Recorder(), Recorder()
            session.declare_subscriber("sim/drone1/truth", truth)
            session.declare_subscriber("groundstation/drone1/state", state)
            out = tmp_path / "flight"
            uri = f"ardrone://127.0.0.1?at_port={at}&navdata_port={navdata}&video_port={video}"
            fly = subprocess.run(
                [sys.executable, "-m", "groundstation.cli", "fly", "--scenario", str(FIG14),
                 "--link", uri, "--json", "--out", str(out), "--zenoh-listen", state_endpoint],
                cwd=REPO_ROOT, capture_output=True, text=True, timeout=FLIGHT_TIMEOUT_S)
            assert fly.returncode == 0, fly.stderr
            summary = json.loads(fly.stdout.splitlines()[-1])
            stdout, stderr = emulator.communicate(timeout=30.0)  # it stops at the mission end
            assert emulator.returncode == 0, stderr
            score = json.loads(stdout.splitlines()[-1])
        finally:
            if emulator.poll() is None:
                emulator.kill()
            if session is not None:
                session.close()

    assert summary["reached"] and summary["outcome"] == "reached", summary
    assert summary["replans"] >= 1  # the unknown obstacle was sensed on the way
    assert score["reached_goal"] and score["collisions"] == 0 and not score["crashed"], score
    link = score["link"]
    assert link["com_lost"] == 0 and link["at_malformed"] == 0 and link["at_non_finite"] == 0
    assert link["configs_applied"] == 9 and link["video_frames_sent"] > 100

    records = list(read_flight_log(out / "flight.jsonl"))
    start_unix_s = records[0]["unix_time_s"]
    on_flight_axis = [{"kind": "truth", "t_s": received - start_unix_s, "x_m": s["x_m"],
                       "y_m": s["y_m"], "z_m": s["z_m"], "yaw_rad": s["yaw_rad"]}
                      for received, s in truth.samples if received >= start_unix_s]
    errors = true_path_errors([*records, *on_flight_axis])
    assert len(errors) > 100  # 20 Hz truth over the whole path following
    rms_m = (sum(e * e for e in errors) / len(errors)) ** 0.5
    assert rms_m < 0.08, f"true path error RMS {rms_m:.3f} m"
    assert len(state.samples) > 50  # the ground station's state flowed on zenoh

    with (out / "flight.mcap").open("rb") as stream:
        counts = Counter(channel.topic for _, channel, _ in make_reader(stream).iter_messages())
    counted = next(r["link_counters"] for r in reversed(records) if r["kind"] == "end")
    at, navdata, video = (counts[ARDRONE_TOPICS[s][0]] for s in ("at", "navdata", "video"))
    assert counted["at_datagrams"] <= at <= counted["at_datagrams"] + 10, (at, counted)
    assert counted["navdata_accepted"] <= navdata <= counted["navdata_accepted"] + 10
    assert abs(video - counted["pave_frames"]) <= 5 and video > 100
