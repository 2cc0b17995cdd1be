"""`python -m sim_bridge`: clear one-line errors, the score at exit, zenoh when asked."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from sim_bridge.truth_publisher import open_session
from tests.sim_bridge.conftest import ScenarioWriter
from tests.support.paths import REPO_ROOT
from tests.support.ports import free_tcp_port


def _run(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sim_bridge", *args],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def _assert_one_line_error(result: subprocess.CompletedProcess[str], *fragments: str) -> None:
    assert result.returncode == 2, result
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("sim_bridge: error: ")
    for fragment in fragments:
        assert fragment in lines[0]
    assert result.stdout == ""


def test_missing_scenario_file(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere.toml"
    _assert_one_line_error(_run("--scenario", str(missing)), str(missing), "cannot read")


def test_bad_sim_table(write_scenario: ScenarioWriter) -> None:
    path = write_scenario("[sim.failsafe]\nheartbeat_timeout_s = -1.0\n")
    _assert_one_line_error(
        _run("--scenario", str(path)), str(path), "[sim.failsafe] heartbeat_timeout_s"
    )


def test_busy_mavlink_port(write_scenario: ScenarioWriter) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        result = _run(
            "--scenario", str(write_scenario()), "--mavlink-port", str(port), "--camera-port", "0"
        )
    _assert_one_line_error(result, "mavlink: cannot listen", "in use")


def test_busy_camera_port(write_scenario: ScenarioWriter) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = _run(
            "--scenario", str(write_scenario()), "--mavlink-port", "0", "--camera-port", str(port)
        )
    _assert_one_line_error(result, f"camera on 127.0.0.1:{port}: cannot listen")


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (("--lockstep",), "--lockstep needs --duration-s"),
        (("--duration-s", "-3"), "--duration-s must be a positive number"),
        # Issue 11, finding 10: tracebacks or silently accepted before.
        (("--mavlink-port", "99999"), "argument --mavlink-port: expected a port in 0..65535"),
        (("--camera-port=-1",), "argument --camera-port: expected a port in 0..65535"),
        (("--mavlink-bind", "999.1.1.1"), "argument --mavlink-bind: expected an IPv4 address"),
        (("--mavlink-gcs", "127.0.0.1:0"), "argument --mavlink-gcs: expected HOST:PORT"),
        (("--zenoh-connect", "tcp/127.0.0.1:99999"), "argument --zenoh-connect: expected a"),
    ],
)
def test_bad_options(write_scenario: ScenarioWriter, args: tuple[str, ...], fragment: str) -> None:
    _assert_one_line_error(_run("--scenario", str(write_scenario()), *args), fragment)


@pytest.mark.realtime  # a separate emulator process
def test_lockstep_run_prints_the_score(write_scenario: ScenarioWriter) -> None:
    result = _run(
        "--scenario",
        str(write_scenario()),
        "--lockstep",
        "--duration-s",
        "30",
        "--mavlink-port",
        "0",
        "--no-camera",
        "--seed",
        "4",
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "sim_bridge: clock: lockstep" in lines
    score = json.loads(lines[-1])
    assert score["schema"] == "sim_bridge.score/1"
    assert (score["sim_time_s"], score["seed"], score["took_off"]) == (30.0, 4, False)
    assert score["link"]["tx_frames"] > 30 * 60  # ATTITUDE + OPTICAL_FLOW at 30 Hz at least
    assert "camera" not in score


@pytest.mark.realtime  # a separate emulator process
def test_sigterm_ends_with_the_score_and_zenoh_carries_the_truth(
    write_scenario: ScenarioWriter,
) -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sim_bridge",
            "--scenario",
            str(write_scenario()),
            "--mavlink-port",
            "0",
            "--camera-port",
            "0",
            "--zenoh-listen",
            endpoint,
        ],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    listener = None
    try:
        assert proc.stdout is not None
        banner = [proc.stdout.readline() for _ in range(5)]
        assert any(line.startswith("sim_bridge: zenoh: sim/drone1/truth") for line in banner)
        listener = open_session([], [endpoint])
        truth = listener.declare_subscriber("sim/drone1/truth")
        score_sub = listener.declare_subscriber("sim/drone1/score")
        deadline = time.monotonic() + 10
        samples: list[dict[str, Any]] = []
        while len(samples) < 5 and time.monotonic() < deadline:
            sample = truth.try_recv()
            if sample is None:
                time.sleep(0.01)
            else:
                samples.append(json.loads(sample.payload.to_bytes()))
        assert len(samples) == 5 and samples[0]["schema"] == "sim_bridge.truth/1"
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        score = json.loads(out.splitlines()[-1])
        assert score["sim_time_s"] > samples[-1]["t_s"]
        deadline = time.monotonic() + 5
        while (published := score_sub.try_recv()) is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert published is not None
        assert json.loads(published.payload.to_bytes())["sim_time_s"] == score["sim_time_s"]
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        if listener is not None:
            listener.close()  # type: ignore[no-untyped-call]
