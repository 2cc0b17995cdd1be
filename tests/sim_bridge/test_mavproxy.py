"""An independent ground station: MAVProxy (PyPI) connects like it does to SITL and logs a tlog
that pymavlink reads back with the emulator's HEARTBEAT, ATTITUDE and OPTICAL_FLOW."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from pymavlink import mavutil

from groundstation.link.mavlink.codec import CodecCounters
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.test_wire_udp import finish, start_emulator
from tests.support.ports import free_udp_port

MAVPROXY = shutil.which("mavproxy.py", path=str(Path(sys.executable).parent))
WANTED = ("HEARTBEAT", "ATTITUDE", "OPTICAL_FLOW")


def _tlog_counts(path: Path) -> Counter[tuple[str, int]]:
    counts: Counter[tuple[str, int]] = Counter()
    if not path.exists():
        return counts
    log = mavutil.mavlink_connection(str(path))
    try:
        while (msg := log.recv_match()) is not None:
            counts[(msg.get_type(), msg.get_srcSystem())] += 1
    finally:
        log.close()
    return counts


@pytest.mark.realtime
def test_mavproxy_records_the_emulator_in_its_tlog(
    write_scenario: ScenarioWriter, tmp_path: Path
) -> None:
    assert MAVPROXY is not None, "MAVProxy is part of the test extra (pip install MAVProxy)"
    gcs_port = free_udp_port()
    emulator = start_emulator(
        write_scenario(),
        "--mavlink-port",
        "0",
        "--mavlink-gcs",
        f"127.0.0.1:{gcs_port}",
        "--no-camera",
        "--keep-running",
    )
    tlog = tmp_path / "flight.tlog"
    mavproxy = subprocess.Popen(
        [
            sys.executable,
            MAVPROXY,
            f"--master=udpin:127.0.0.1:{gcs_port}",
            "--non-interactive",
            f"--logfile={tlog}",
            f"--state-basedir={tmp_path}",
        ],
        cwd=tmp_path,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        deadline = time.monotonic() + 30
        counts = _tlog_counts(tlog)
        while time.monotonic() < deadline and not all(counts[(k, 1)] >= 3 for k in WANTED):
            time.sleep(1.0)
            counts = _tlog_counts(tlog)
    finally:
        mavproxy.terminate()
        try:
            mp_out, _ = mavproxy.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            mavproxy.kill()
            mp_out, _ = mavproxy.communicate()
        emulator.terminate()
        _, score = finish(emulator)
    assert all(counts[(k, 1)] >= 3 for k in WANTED), (counts, mp_out)
    assert "Detected vehicle 1:1" in mp_out
    # MAVProxy's own chatter reached the vehicle, was well formed and is all accounted for.
    link = score["link"]
    assert link["rx_datagrams"] > 0
    assert (
        link["accepted"] + sum(link[k] for k in CodecCounters.REJECTIONS)
        == link["rx_datagrams"]
    )
    assert link["rx_bad_crc"] == link["rx_bad_magic"] == link["rx_truncated"] == 0
