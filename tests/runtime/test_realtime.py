"""Real time, real sockets: the default room flown by `groundstation fly`.

1. In process (no `--link`): the emulator's MAVLink endpoint and camera server on free
   ports, as ArduPilot (the default) and as PX4, the ground station's MAVLink adapter over
   real UDP flying each with velocity setpoints; pymavlink reads the .tlog.
2. Three processes: `python -m sim_bridge`, `groundstation fly --link mavlink+udp://...`,
   and a zenoh observer that counts the state messages and sends a new goal on arrival.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from groundstation.cli import main
from groundstation.runtime.flight_log import read_flight_log
from tests.runtime.processes import Process
from tests.support.paths import CONFIGS, REPO_ROOT
from tests.support.ports import free_tcp_port, free_udp_port

pytestmark = pytest.mark.realtime

PYTHON = sys.executable
GOAL = (2.0, 2.5)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_fly_in_process_in_real_time_over_udp(tmp_path: Path, autopilot: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rt"
    zenoh = f"tcp/127.0.0.1:{free_tcp_port()}"
    scenario = tmp_path / "room.toml"
    scenario.write_text((CONFIGS / "fig14_room.toml").read_text()
                        + f'\n[sim.mavlink]\nautopilot = "{autopilot}"\n')
    began = time.monotonic()
    assert main(["fly", "--json", "--out", str(out), "--zenoh-listen", zenoh,
                 "--scenario", str(scenario)]) == 0
    assert time.monotonic() - began > 20.0  # real time: the flight takes its time
    summary = json.loads(capsys.readouterr().out)
    assert summary["reached"] and summary["collisions"] == 0 and summary["replans"] >= 1
    assert summary["true_path_error_rms_m"] < 0.05 and summary["true_path_error_max_m"] < 0.15
    assert summary["latency_ms_p99"] is not None and summary["latency_ms_p99"] < 200.0
    header = next(read_flight_log(out / "flight.jsonl"))
    assert header["mode"] == "realtime" and header["localization"] == "thread"
    # pymavlink reads the .tlog: both sides of the link, the mode changes, the take-off; the
    # setpoints and the tile fixes sent as external vision.
    tlog = mavutil.mavlink_connection(str(out / "flight.tlog"))
    seen: Counter[tuple[int, str]] = Counter()
    acks = set()
    try:
        while (message := tlog.recv_match()) is not None:
            seen[(message.get_srcSystem(), message.get_type())] += 1
            if message.get_type() == "COMMAND_ACK":
                acks.add(message.command)
    finally:
        tlog.close()
    assert seen[(255, "HEARTBEAT")] >= 20 and seen[(1, "HEARTBEAT")] >= 20
    assert seen[(255, "SET_POSITION_TARGET_LOCAL_NED")] >= 15 * 15
    assert seen[(255, "VISION_POSITION_ESTIMATE")] >= 10 * 15 and seen[(255, "MANUAL_CONTROL")] == 0
    assert seen[(1, "ATTITUDE")] >= 25 * 20 and seen[(1, "OBSTACLE_DISTANCE")] >= 100
    assert {mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, mavutil.mavlink.MAV_CMD_DO_SET_MODE} <= acks


def test_sim_bridge_fly_and_a_zenoh_observer_in_three_processes(tmp_path: Path) -> None:
    vehicle, gcs = free_udp_port(), free_udp_port()
    camera, zenoh_port = free_tcp_port(), free_tcp_port()
    zenoh = f"tcp/127.0.0.1:{zenoh_port}"
    config = tmp_path / "wait.toml"
    config.write_text("[runtime.mission]\narrival_hover_s = 5.0\n")  # time to send a goal
    scenario = CONFIGS / "fig14_room.toml"
    sim = Process([PYTHON, "-m", "sim_bridge", "--scenario", str(scenario), "--mavlink-port",
                   str(vehicle), "--camera-port", str(camera), "--mavlink-gcs",
                   f"127.0.0.1:{gcs}"], REPO_ROOT)
    fly = observer = None
    try:
        sim.wait_for_line("sim_bridge: clock: real time", 20.0)
        fly = Process([PYTHON, "-m", "groundstation.cli", "fly", "--link",
                       f"mavlink+udp://127.0.0.1:{gcs}", "--scenario", str(scenario),
                       "--config", str(config), "--zenoh-listen", zenoh, "--json", "--out",
                       str(tmp_path / "flight")], REPO_ROOT)
        fly.wait_for_line("takeoff", 20.0)  # connected, and the bus is listening
        observer = Process([PYTHON, "-m", "tests.runtime.zenoh_observer", "--connect", zenoh,
                            "--goal", str(GOAL[0]), str(GOAL[1]), "--duration-s", "100",
                            "--out", str(tmp_path / "observed.json")], REPO_ROOT)
        assert fly.finish(120.0) == 0, "".join(fly.stderr)[-3000:]
        assert observer.finish(30.0) == 0, "".join(observer.stderr)[-3000:]
        assert sim.finish(30.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        for process in (observer, fly, sim):
            if process is not None:
                if process.proc.poll() is None:
                    process.proc.kill()
                process.finish(5.0)

    summary = json.loads(fly.stdout[-1])
    assert summary["reached"] and summary["outcome"] == "reached"
    assert summary["collisions"] is None and summary["true_path_error_rms_m"] is None
    records = list(read_flight_log(Path(summary["log"])))
    messages = [r["message"] for r in records if r["kind"] == "event"]
    first, asked, second = (messages.index("hover: arrived at (3, 3)"),
                            messages.index(f"new goal ({GOAL[0]:g}, {GOAL[1]:g})"),
                            messages.index(f"hover: arrived at ({GOAL[0]:g}, {GOAL[1]:g})"))
    assert first < asked < second
    assert [r["reason"] for r in records if r["kind"] == "path"][-1] == "goal"
    last = [r["estimate"] for r in records if r["kind"] == "tick" and r["estimate"]][-1]
    assert math.hypot(last["x_m"] - GOAL[0], last["y_m"] - GOAL[1]) < 0.05
    # The emulator's truth agrees: it ended where the new goal is, without a collision.
    score: dict[str, Any] = json.loads(sim.stdout[-1])
    assert score["collisions"] == 0 and score["reached_goal"]
    assert score["final_distance_to_goal_m"] == pytest.approx(math.dist(GOAL, (3.0, 3.0)),
                                                              abs=0.05)
    # The third process heard the state at the tick rate, and its goal was accepted.
    observed = json.loads((tmp_path / "observed.json").read_text())
    assert [r["accepted"] for r in observed["replies"]] == [True]
    following = [t for t, phase, _ in observed["states"] if phase == "follow"]
    assert len(following) > 100
    rate_hz = (len(following) - 1) / (following[-1] - following[0])
    assert 14.0 <= rate_hz <= 16.0
    # Path, obstacles and events: published on change, each with its schema.
    by_schema: dict[str, list[dict[str, Any]]] = {}
    for payload in observed["others"]:
        by_schema.setdefault(payload["schema"], []).append(payload)
    paths = by_schema["groundstation.path/1"]
    assert [p["revision"] for p in paths] == list(range(paths[0]["revision"],
                                                        paths[-1]["revision"] + 1))
    assert "replan" in [p["reason"] for p in paths] and paths[-1]["reason"] == "goal"
    assert paths[-1]["goal"] == {"x_m": GOAL[0], "y_m": GOAL[1]}
    assert by_schema["groundstation.obstacles/1"][-1]["sensed"]
    kinds = {e["kind"] for e in by_schema["groundstation.event/1"]}
    assert {"phase", "replan", "command"} <= kinds
