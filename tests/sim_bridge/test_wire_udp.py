"""`python -m sim_bridge` in its own process, flown over real UDP by a plain pymavlink client."""

from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import CodecCounters
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import UdpGcs
from tests.support.paths import REPO_ROOT

STEP = 0.2
FINAL_MPS = 7.27 * STEP


@pytest.fixture
def gcs() -> Iterator[UdpGcs]:
    client = UdpGcs()
    yield client
    client.close()


def start_emulator(scenario: Path, *args: str) -> subprocess.Popen[str]:
    """The emulator flying the generic personality (an `--autopilot` in `args` overrides it)."""
    return subprocess.Popen(
        [sys.executable, "-m", "sim_bridge", "--scenario", str(scenario), "--autopilot", "generic",
         *args],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(proc: subprocess.Popen[str], timeout_s: float = 15.0) -> tuple[list[str], dict]:  # type: ignore[type-arg]
    """Wait for the emulator to exit; its stdout lines and the JSON score (the last line)."""
    try:
        out, err = proc.communicate(timeout=timeout_s)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    lines = out.splitlines()
    return lines, json.loads(lines[-1])


def landed_state_is(state: int) -> Callable[[Any], bool]:
    """A `UdpGcs.pump` predicate: an EXTENDED_SYS_STATE reporting `state`."""
    return lambda m: bool(m.get_type() == "EXTENDED_SYS_STATE" and m.landed_state == state)


def _crossing_time_s(samples: list[tuple[float, float]], level: float) -> float:
    """First time the sampled signal reaches `level`, linearly interpolated."""
    for (t0, v0), (t1, v1) in itertools.pairwise(samples):
        if v0 < level <= v1:
            return t0 + (level - v0) / (v1 - v0) * (t1 - t0)
    raise AssertionError(f"never reached {level}")


@pytest.mark.realtime
def test_plain_client_arms_takes_off_and_measures_the_step_response(
    write_scenario: ScenarioWriter, gcs: UdpGcs
) -> None:
    # Facing +y from (0.5, 0.5): the step and the coasting after it stay clear of everything.
    proc = start_emulator(
        write_scenario("[sim]\nstart_yaw_rad = 1.5707963\n"),
        "--mavlink-port",
        "0",
        "--mavlink-gcs",
        f"127.0.0.1:{gcs.port}",
        "--camera-port",
        "0",
    )
    try:
        # Heartbeats reach the address given as --mavlink-gcs, from system 1.
        hb = gcs.pump(15.0, lambda m: m.get_type() == "HEARTBEAT")
        assert hb is not None and hb.get_srcSystem() == 1 and hb.type == mavlink.MAV_TYPE_QUADROTOR
        gcs.stick = (0, 0, 0, 0)
        gcs.pump(1.2)
        assert len([m for _, m in gcs.of_type("HEARTBEAT") if m.get_srcSystem() == 1]) >= 2

        # Take-off while disarmed is refused, with the MAV_RESULT saying why.
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
        armed = gcs.pump(
            2.0,
            lambda m: (
                m.get_type() == "HEARTBEAT" and m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            ),
        )
        assert armed is not None
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF) == mavlink.MAV_RESULT_ACCEPTED
        in_air = gcs.pump(8.0, landed_state_is(mavlink.MAV_LANDED_STATE_IN_AIR))
        assert in_air is not None

        # Malformed datagrams are counted (SYS_STATUS errors_comm) and change nothing.
        gcs.send_raw(b"definitely not mavlink")
        gcs.send_raw(bytes(gcs.mav.heartbeat_encode(6, 8, 0, 0, 0).pack(gcs.mav))[:-3])
        status = gcs.pump(3.0, lambda m: m.get_type() == "SYS_STATUS" and m.errors_comm >= 2)
        assert status is not None and status.errors_comm == 2

        # A MANUAL_CONTROL step of 0.2 (x = 200): eq. (1) says 63 % of 7.27 x 0.2 m/s is
        # reached 0.1 s (dead time) + 1.05 s (time constant) after the step.
        gcs.pump(1.0)
        gcs.stick = (int(STEP * 1000), 0, 0, 0)
        n_before = len(gcs.stick_sent_at)
        gcs.pump(1.6)
        gcs.stick = (0, 0, 0, 0)
        stepped_at = gcs.stick_sent_at[n_before]
        flows = gcs.of_type("OPTICAL_FLOW")
        # Vehicle clock = receive time - offset (loopback: the smallest difference).
        offset = min(t - m.time_usec * 1e-6 for t, m in flows)
        samples = [(m.time_usec * 1e-6, m.flow_comp_m_x) for _, m in flows]
        t63 = _crossing_time_s(samples, FINAL_MPS * (1 - math.exp(-1)))
        assert t63 - (stepped_at - offset) == pytest.approx(1.15, abs=0.05)
        t_last, v_last = samples[-1]
        since_step = t_last - (stepped_at - offset)
        assert v_last == pytest.approx(
            FINAL_MPS * (1 - math.exp(-(since_step - 0.1) / 1.05)), abs=0.05
        )
        att = gcs.of_type("ATTITUDE")[-1][1]
        assert att.pitch < 0  # still accelerating forward: nose down

        # The bottom camera is advertised and serves JPEG frames there.
        info = gcs.pump(3.0, lambda m: m.get_type() == "VIDEO_STREAM_INFORMATION")
        assert info is not None and info.uri.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(
            info.uri.replace("stream.mjpg", "snapshot.jpg"), timeout=5
        ) as r:
            jpeg = r.read()
            assert float(r.headers["X-Timestamp"]) > 0
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert image is not None and image.shape == (240, 320)

        # Land: it descends, disarms, and the mission ends by itself with the score.
        assert gcs.command(mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
        landed = gcs.pump(8.0, landed_state_is(mavlink.MAV_LANDED_STATE_ON_GROUND))
        assert landed is not None
        t_landed = time.monotonic()
        gcs.pump(0.5)
    finally:
        lines, score = finish(proc)
    assert time.monotonic() - t_landed < 6.0
    assert lines[0].startswith("sim_bridge: scenario test_room")
    assert any(line.startswith("sim_bridge: mavlink: udp 127.0.0.1:") for line in lines)
    assert score["took_off"] and score["phase"] == "landed" and not score["armed"]
    assert score["collisions"] == 0, score["events"]
    link = score["link"]
    assert link["rx_bad_magic"] == 1 and link["rx_truncated"] == 1
    rejected = sum(link[k] for k in CodecCounters.REJECTIONS)
    assert link["accepted"] + rejected == link["rx_datagrams"]
    assert score["camera"]["frames_served"] >= 1
