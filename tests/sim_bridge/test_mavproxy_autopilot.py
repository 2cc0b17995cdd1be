"""MAVProxy (PyPI), driven by its own command line on stdin, against `--autopilot ardupilot`:
it loads the parameters (MAVFTP is refused, so PARAM_REQUEST_LIST), shows and sets them (the
set persists in `--mavlink-params-file`), asks for the version, and changes mode to GUIDED
once the vehicle has the vision fixes and EKF origin a real ArduCopter needs indoors."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.mavlink.parameters import ARDUPILOT
from tests.sim_bridge.conftest import ROOM
from tests.sim_bridge.test_mavproxy import MAVPROXY
from tests.sim_bridge.test_wire_udp import finish, start_emulator
from tests.support.ports import free_udp_port

ORIGIN = (473_977_420, 85_455_940, 488_000)
START_NED = (0.5, -0.5, 0.0)  # the scenario's start (0.5, 0.5) on the floor, in local NED


class Console:
    """MAVProxy's interactive console over pipes: commands in, every output line kept."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, str(MAVPROXY), *args], cwd=cwd, stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def send(self, command: str) -> int:
        """Type `command`; the index of the first output line that can answer it."""
        assert self.proc.stdin is not None
        mark = len(self.lines)
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def wait_for(self, text: str, since: int = 0, timeout_s: float = 10.0) -> str:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for line in self.lines[since:]:
                if text in line:
                    return line
            time.sleep(0.1)
        raise AssertionError(f"MAVProxy never printed {text!r}:\n" + "\n".join(self.lines))

    def close(self) -> None:
        """SIGTERM asks it to stop; the end of its input lets the console loop see that."""
        self.proc.terminate()
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self._reader.join()
        assert self.proc.stdout is not None
        self.proc.stdout.close()


class VisionFeeder:
    """The indoor position source: the EKF origin once, then a fix of the start pose at 10 Hz,
    stamped with the vehicle's clock (learnt from its ATTITUDE), sent with pymavlink."""

    def __init__(self, vehicle: tuple[str, int]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self._vehicle = vehicle
        self._mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=197)
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _send(self, message: mavlink.MAVLink_message) -> None:
        self.sock.sendto(bytes(message.pack(self._mav)), self._vehicle)

    def _run(self) -> None:
        self._send(self._mav.set_gps_global_origin_encode(1, *ORIGIN))
        boot_ms = 0
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                data = b""
            for m in self._parser.parse_buffer(data) or []:
                if m.get_type() == "ATTITUDE":
                    boot_ms = m.time_boot_ms
            self._send(self._mav.vision_position_estimate_encode(
                boot_ms * 1000, *START_NED, 0.0, 0.0, 0.0))

    def __enter__(self) -> VisionFeeder:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


@dataclass
class Session:
    """One emulated ArduCopter and the MAVProxy on it, for the whole module."""

    console: Console
    params_file: Path
    vehicle_port: int


@pytest.fixture(scope="module")
def mavproxy(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Session]:
    assert MAVPROXY is not None, "MAVProxy is part of the test extra (pip install MAVProxy)"
    folder = tmp_path_factory.mktemp("mavproxy_ardupilot")
    scenario = folder / "room.toml"
    scenario.write_text(ROOM.format(name="mavproxy_room", goal_x=3.0, goal_y=3.0), "utf-8")
    gcs_port, vehicle_port = free_udp_port(), free_udp_port()
    params_file = folder / "params.json"
    emulator = start_emulator(
        scenario, "--autopilot", "ardupilot", "--mavlink-port", str(vehicle_port),
        "--mavlink-gcs", f"127.0.0.1:{gcs_port}", "--mavlink-params-file", str(params_file),
        "--no-camera", "--keep-running")
    console = Console([f"--master=udpin:127.0.0.1:{gcs_port}", f"--state-basedir={folder}",
                       f"--logfile={folder / 'flight.tlog'}"], folder)
    try:
        console.wait_for("Detected vehicle 1:1", timeout_s=15.0)
        yield Session(console, params_file, vehicle_port)
    finally:
        console.close()
        emulator.terminate()
        finish(emulator)


@pytest.mark.realtime
def test_mavproxy_loads_shows_and_sets_parameters(mavproxy: Session) -> None:
    console, params_file = mavproxy.console, mavproxy.params_file
    console.wait_for(f"Received {len(ARDUPILOT)} parameters", timeout_s=15.0)
    listed = console.send("param show *")
    for spec in ARDUPILOT:
        console.wait_for(spec.name, since=listed)
    shown = console.send("param show FS_GCS_TIMEOUT")
    assert console.wait_for("FS_GCS_TIMEOUT", since=shown).split()[-1] == "5.0"
    console.send("param set FS_GCS_TIMEOUT 9")
    end = time.monotonic() + 5.0
    while not (params_file.exists() and json.loads(params_file.read_text())["values"]):
        assert time.monotonic() < end, "the set never reached the vehicle's parameter file"
        time.sleep(0.1)
    assert json.loads(params_file.read_text())["values"] == {"FS_GCS_TIMEOUT": 9.0}
    shown = console.send("param show FS_GCS_TIMEOUT")
    assert console.wait_for("FS_GCS_TIMEOUT", since=shown).split()[-1] == "9.0"
    console.send("version")  # MAVProxy asks for AUTOPILOT_VERSION; `status` shows the answer
    end = time.monotonic() + 5.0
    while not any("AUTOPILOT_VERSION {" in line for line in console.lines):
        assert time.monotonic() < end, "no AUTOPILOT_VERSION"
        console.send("status AUTOPILOT_VERSION")
        time.sleep(0.5)
    assert not any("fence breach" in line for line in console.lines)


@pytest.mark.realtime
def test_mavproxy_mode_guided_is_refused_without_vision_and_accepted_with_it(
    mavproxy: Session,
) -> None:
    console = mavproxy.console
    console.wait_for("Mode STABILIZE", timeout_s=15.0)
    asked = console.send("mode GUIDED")
    console.wait_for("DO_SET_MODE: FAILED", since=asked)
    with VisionFeeder(("127.0.0.1", mavproxy.vehicle_port)):
        time.sleep(1.0)  # a few fixes: the vehicle has a position estimate
        asked = console.send("mode GUIDED")
        console.wait_for("DO_SET_MODE: ACCEPTED", since=asked)
        console.wait_for("Mode GUIDED", since=asked)
