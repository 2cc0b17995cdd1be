"""Two drones swapping places head-on, in real time, in three processes (issue 16): one
`python -m sim_bridge` with the two-vehicle room (each vehicle on its own MAVLink and camera
ports), and one `groundstation fly --vehicle NAME --link mavlink+udp://...` for each, their
two zenoh sessions one network on loopback (alpha listens, bravo listens on its own port and
connects to alpha's). Each ground station hears the other's state and path over zenoh only.
"""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path
from typing import Any

import pytest

from tests.runtime.processes import Process, end_all, final_score
from tests.support.paths import CONFIGS, REPO_ROOT
from tests.support.ports import free_tcp_port

pytestmark = pytest.mark.realtime

SCENARIO = CONFIGS / "two_drones_swap.toml"
BODY_RADIUS_M, SAFETY_MARGIN_M = 0.2, 0.25  # configs/default.toml's, both vehicles
FLIGHT_TIMEOUT_S = 240.0


def _free_pair(kind: socket.SocketKind) -> int:
    """A port p with p and p + 1 both free on 127.0.0.1 (the emulator gives vehicle k its
    command line's port + k)."""
    for _ in range(50):
        with socket.socket(socket.AF_INET, kind) as first:
            first.bind(("127.0.0.1", 0))
            port = first.getsockname()[1]
            with socket.socket(socket.AF_INET, kind) as second:
                try:
                    second.bind(("127.0.0.1", port + 1))
                except OSError:
                    continue
                return int(port)
    raise AssertionError("no two consecutive free ports")


def _fly(name: str, gcs_port: int, out: Path, *bus: str) -> Process:
    return Process([sys.executable, "-m", "groundstation.cli", "fly", "--scenario",
                    str(SCENARIO), "--vehicle", name, "--link",
                    f"mavlink+udp://127.0.0.1:{gcs_port}", *bus, "--json", "--out",
                    str(out / name)], REPO_ROOT)


def test_two_ground_stations_over_zenoh_swap_places_without_meeting(tmp_path: Path) -> None:
    vehicle, gcs = _free_pair(socket.SOCK_DGRAM), _free_pair(socket.SOCK_DGRAM)
    camera = _free_pair(socket.SOCK_STREAM)
    alpha_bus = f"tcp/127.0.0.1:{free_tcp_port()}"
    bravo_bus = f"tcp/127.0.0.1:{free_tcp_port()}"
    sim = Process([sys.executable, "-m", "sim_bridge", "--scenario", str(SCENARIO),
                   "--mavlink-port", str(vehicle), "--camera-port", str(camera),
                   "--mavlink-gcs", f"127.0.0.1:{gcs}"], REPO_ROOT)
    alpha = bravo = None
    try:
        sim.wait_for_line("sim_bridge: clock: real time", 30.0)
        alpha = _fly("alpha", gcs, tmp_path, "--zenoh-listen", alpha_bus)
        bravo = _fly("bravo", gcs + 1, tmp_path, "--zenoh-listen", bravo_bus,
                     "--zenoh-connect", alpha_bus)
        codes = (alpha.finish(FLIGHT_TIMEOUT_S), bravo.finish(FLIGHT_TIMEOUT_S))
        assert codes == (0, 0), "".join(alpha.stderr[-30:] + bravo.stderr[-30:])
        assert sim.finish(60.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        end_all(alpha, bravo, sim)

    summaries: dict[str, dict[str, Any]] = {
        name: json.loads(process.stdout[-1])
        for name, process in (("alpha", alpha), ("bravo", bravo)) if process is not None}
    assert all(s["reached"] for s in summaries.values()), summaries
    score = final_score(sim)
    assert score["schema"] == "sim_bridge.fleet_score/1"
    by_name = dict(zip(("alpha", "bravo"), score["vehicles"], strict=True))
    print(json.dumps({"fleet": {k: score[k] for k in ("reached_goal", "collisions")},
                      **{name: {k: s[k] for k in ("reached_goal", "collisions",
                                                 "min_vehicle_separation_m", "flight_time_s")}
                         for name, s in by_name.items()}}))
    assert score["reached_goal"] == 2 and score["collisions"] == 0, score
    least_m = min(s["min_vehicle_separation_m"] for s in by_name.values())
    assert least_m >= 2 * BODY_RADIUS_M + SAFETY_MARGIN_M, least_m
