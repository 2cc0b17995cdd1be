"""An independent client: MAVSDK (PyPI `mavsdk`, its native library in-process) flies the
emulator as PX4 and as ArduPilot, over real UDP, in real time.

The vision fixes a real indoor vehicle would get from its camera come from the emulator's
truth (received over zenoh) and go to the vehicle as VISION_POSITION_ESTIMATE (plus the EKF
origin ArduPilot needs), sent with pymavlink; speeds are judged on the same truth. MAVSDK talks
as system 255 (QGroundControl's id, ArduPilot's SYSID_MYGCS default), component 190.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import mavsdk
import pytest
from mavsdk.plugins.action import Action
from mavsdk.plugins.info import Info
from mavsdk.plugins.offboard import Offboard, VelocityNedYaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import FlightMode, Telemetry
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.truth_publisher import open_session, truth_key
from tests.sim_bridge.conftest import ROOM
from tests.sim_bridge.test_wire_udp import REPO_ROOT
from tests.support.ports import free_tcp_port, free_udp_port

pytestmark = pytest.mark.realtime

ORIGIN = (473_977_420, 85_455_940, 488_000)  # lat e7, lon e7, alt mm: any fixed place
SPEED_MPS = 0.3
TAKEOFF_M = 1.0
FAILSAFE_PARAM = {"px4": "COM_OF_LOSS_T", "ardupilot": "FS_GCS_TIMEOUT"}
SETPOINT_TIMEOUT_S = {"px4": 1.5, "ardupilot": 3.0}  # COM_OF_LOSS_T as set below; GUID_TIMEOUT


@dataclass
class Flight:
    """The emulator process, MAVSDK on it, the truth it publishes and the fixes we feed it."""

    autopilot: str
    emulator: subprocess.Popen[str]
    mavsdk: Any
    system: Any
    vision: socket.socket
    vehicle_port: int
    truth: list[dict[str, Any]] = field(default_factory=list)
    modes: list[FlightMode] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)  # STATUSTEXT, to explain a refusal
    feeding: threading.Event = field(default_factory=threading.Event)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self.telemetry = Telemetry(self.system)
        self.action = Action(self.system)
        self.offboard = Offboard(self.system)
        self.param = Param(self.system)
        self.info = Info(self.system)
        self._mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=197)  # a VIO source
        self.telemetry.subscribe_flight_mode(lambda mode, _: self._note_mode(mode))
        self.telemetry.subscribe_status_text(lambda text, _: self.texts.append(text.text))

    def _note_mode(self, mode: FlightMode) -> None:
        with self.lock:
            if not self.modes or self.modes[-1] != mode:
                self.modes.append(mode)

    def on_truth(self, sample: Any) -> None:
        """A truth sample: keep it, and while feeding send it as a vision fix."""
        truth = json.loads(sample.payload.to_bytes())
        with self.lock:
            self.truth.append(truth)
        if self.feeding.is_set():
            fix = self._mav.vision_position_estimate_encode(
                round(truth["t_s"] * 1e6), truth["x_m"], -truth["y_m"], -truth["z_m"],
                truth["roll_rad"], truth["pitch_rad"], -truth["yaw_rad"])
            self.vision.sendto(bytes(fix.pack(self._mav)), ("127.0.0.1", self.vehicle_port))

    def start_vision(self) -> None:
        origin = self._mav.set_gps_global_origin_encode(1, *ORIGIN)
        self.vision.sendto(bytes(origin.pack(self._mav)), ("127.0.0.1", self.vehicle_port))
        self.feeding.set()

    def latest(self) -> dict[str, Any]:
        with self.lock:
            return self.truth[-1]

    def since(self, t_s: float) -> list[dict[str, Any]]:
        with self.lock:
            return [s for s in self.truth if s["t_s"] >= t_s]

    def do(self, call: Callable[[], object]) -> None:
        """A MAVSDK request that must succeed; a refusal fails with the vehicle's STATUSTEXTs."""
        try:
            call()
        except mavsdk.MavsdkError as e:
            raise AssertionError(f"{e}; the vehicle said {self.texts}") from e

    def seen_modes(self) -> list[FlightMode]:
        with self.lock:
            return list(self.modes)


def wait_for(what: str, predicate: Callable[[], bool], timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < end, f"not within {timeout_s} s: {what}"
        time.sleep(0.05)


def wait_for_position(flight: Flight) -> None:
    """Until the vehicle reports a position (LOCAL_POSITION_NED: its estimate is valid)."""
    wait_for("LOCAL_POSITION_NED", lambda: math.isfinite(
        flight.telemetry.position_velocity_ned().position.north_m), 3.0)


def _speed(samples: list[dict[str, Any]]) -> float:
    return max(math.hypot(s["vx_mps"], s["vy_mps"]) for s in samples)


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def flight(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
           ) -> Iterator[Flight]:
    autopilot: str = request.param
    folder = tmp_path_factory.mktemp(f"mavsdk_{autopilot}")
    scenario = folder / "room.toml"
    # Start (0.5, 0.5) facing +x; the flight goes west (+y) along x = 0.5, clear of everything.
    scenario.write_text(ROOM.format(name="mavsdk_room", goal_x=3.0, goal_y=3.0), "utf-8")
    gcs_port, vehicle_port = free_udp_port(), free_udp_port()
    zenoh_endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    emulator = subprocess.Popen(
        [sys.executable, "-m", "sim_bridge", "--scenario", str(scenario), "--autopilot",
         autopilot, "--mavlink-port", str(vehicle_port), "--mavlink-gcs",
         f"127.0.0.1:{gcs_port}", "--zenoh-listen", zenoh_endpoint, "--no-camera",
         "--keep-running"],
        cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    config = mavsdk.Configuration.create_manual(255, 190, True)
    sdk = mavsdk.Mavsdk(config)
    session = open_session([], [zenoh_endpoint])
    vision = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{gcs_port}")
        system = sdk.first_autopilot(15.0)
        assert system is not None, "MAVSDK found no autopilot"
        run = Flight(autopilot, emulator, sdk, system, vision, vehicle_port)
        subscriber = session.declare_subscriber(truth_key("drone1"), run.on_truth)
        wait_for("truth over zenoh", lambda: bool(run.truth), 10.0)
        yield run
        subscriber.undeclare()
    finally:
        session.close()
        sdk.destroy()
        vision.close()
        emulator.terminate()
        _, err = emulator.communicate(timeout=15)
        assert emulator.returncode == 0, err


def test_mavsdk_sees_the_autopilot_its_mode_and_version(flight: Flight) -> None:
    expected = (mavsdk.Autopilot.PX4 if flight.autopilot == "px4"
                else mavsdk.Autopilot.ARDUPILOT)
    assert flight.system.autopilot_type() == expected
    # PX4 boots in POSCTL, which falls back to ALTCTL without a position; ArduCopter STABILIZE.
    boot = ({FlightMode.POSCTL, FlightMode.ALTCTL} if flight.autopilot == "px4"
            else {FlightMode.STABILIZED})
    wait_for("the boot mode", lambda: flight.telemetry.flight_mode() in boot, 5.0)
    version = None
    end = time.monotonic() + 5.0
    while version is None and time.monotonic() < end:
        try:
            version = flight.info.get_version()
        except mavsdk.MavsdkError:
            time.sleep(0.2)  # INFORMATION_NOT_RECEIVED_YET: MAVSDK asks once a second
    assert version is not None
    ours = [int(v) for v in importlib.metadata.version("groundstation").split(".")[:3]]
    assert [version.flight_sw_major, version.flight_sw_minor, version.flight_sw_patch] == ours


def test_mavsdk_reads_and_sets_a_failsafe_timeout(flight: Flight) -> None:
    name = FAILSAFE_PARAM[flight.autopilot]
    default = {"px4": 1.0, "ardupilot": 5.0}[flight.autopilot]
    assert flight.param.get_param_float(name) == default
    new = SETPOINT_TIMEOUT_S["px4"] if flight.autopilot == "px4" else 7.5
    flight.param.set_param_float(name, new)
    assert flight.param.get_param_float(name) == new
    if flight.autopilot == "px4":
        assert flight.param.get_param_int("COM_DL_LOSS_T") == 5  # an INT32, bytewise (indoor)
    everything = flight.param.get_all_params()
    assert len(everything.float_params) + len(everything.int_params) >= 15


def test_mavsdk_health_becomes_armable_once_vision_fixes_flow(flight: Flight) -> None:
    flight.start_vision()
    wait_for("armable and a local position", lambda: (
        (h := flight.telemetry.health()).is_armable and h.is_local_position_ok), 5.0)
    wait_for_position(flight)
    pos = flight.telemetry.position_velocity_ned().position
    truth = flight.latest()
    assert math.dist((pos.north_m, pos.east_m), (truth["x_m"], -truth["y_m"])) < 0.1
    wait_for("GLOBAL_POSITION_INT (the EKF origin is set)", lambda: math.isfinite(
        flight.telemetry.position().latitude_deg), 2.0)
    assert flight.telemetry.position().latitude_deg == pytest.approx(ORIGIN[0] * 1e-7, abs=1e-4)


def test_mavsdk_takes_off_flies_offboard_velocity_holds_and_lands(flight: Flight) -> None:
    flight.start_vision()
    wait_for_position(flight)
    wait_for("armable", lambda: flight.telemetry.health().is_armable, 5.0)
    flight.do(lambda: flight.action.set_takeoff_altitude(TAKEOFF_M))
    flight.do(flight.action.arm)
    flight.do(flight.action.takeoff)
    wait_for("at the take-off height", lambda: abs(flight.latest()["z_m"] - TAKEOFF_M) < 0.1,
             15.0)
    hover = FlightMode.HOLD if flight.autopilot == "px4" else FlightMode.OFFBOARD
    wait_for("hovering after take-off", lambda: flight.telemetry.flight_mode() == hover, 5.0)
    wait_for("a home (set at arming)", lambda: flight.telemetry.health().is_home_position_ok,
             3.0)  # MAVSDK asks for HOME_POSITION every 2 s until it has one
    down = flight.telemetry.distance_sensor()  # MAVSDK keeps the last: the downward one
    assert down.orientation.pitch_deg == 270 and abs(down.current_distance_m - TAKEOFF_M) < 0.15
    assert flight.texts  # STATUSTEXT reaches MAVSDK (mode changes, the EKF origin)

    yaw_deg = -math.degrees(flight.latest()["yaw_rad"])
    # West (room +y) is NED -east; the setpoint stream must flow before PX4 takes OFFBOARD.
    flight.offboard.set_velocity_ned(VelocityNedYaw(0.0, -SPEED_MPS, 0.0, yaw_deg))
    time.sleep(1.2)
    flight.do(flight.offboard.start)
    wait_for("OFFBOARD", lambda: flight.telemetry.flight_mode() == FlightMode.OFFBOARD, 3.0)
    time.sleep(3.5)
    window = flight.since(flight.latest()["t_s"] - 1.5)
    mean_vy = sum(s["vy_mps"] for s in window) / len(window)
    assert abs(mean_vy - SPEED_MPS) <= 0.1 * SPEED_MPS, mean_vy
    assert flight.telemetry.velocity_ned().east_m_s == pytest.approx(-SPEED_MPS, abs=0.05)
    assert max(abs(s["vx_mps"]) for s in window) < 0.05

    flight.offboard.destroy()  # the setpoint stream stops; the mode is left to the autopilot
    stopped_s = flight.latest()["t_s"]
    timeout_s = SETPOINT_TIMEOUT_S[flight.autopilot]
    time.sleep(timeout_s - 0.7)
    assert _speed(flight.since(flight.latest()["t_s"] - 0.3)) > 0.8 * SPEED_MPS  # not yet
    if flight.autopilot == "px4":  # COM_OF_LOSS_T: out of OFFBOARD into Hold
        wait_for("Hold after the offboard loss",
                 lambda: flight.telemetry.flight_mode() == FlightMode.HOLD, 2.0)
    wait_for("stopped", lambda: _speed(flight.since(flight.latest()["t_s"] - 0.3)) < 0.05,
             6.0)
    assert flight.latest()["t_s"] - stopped_s >= timeout_s
    if flight.autopilot == "ardupilot":  # GUID_TIMEOUT stops it but stays in GUIDED
        assert flight.telemetry.flight_mode() == FlightMode.OFFBOARD
        flight.action.hold()  # LOITER, which MAVSDK calls HOLD
        wait_for("LOITER", lambda: flight.telemetry.flight_mode() == FlightMode.HOLD, 3.0)
    held = flight.latest()
    time.sleep(1.5)
    assert math.dist((flight.latest()["x_m"], flight.latest()["y_m"]),
                     (held["x_m"], held["y_m"])) < 0.1

    flight.action.land()
    wait_for("LAND", lambda: flight.telemetry.flight_mode() == FlightMode.LAND, 3.0)
    wait_for("landed and disarmed", lambda: not flight.latest()["armed"], 15.0)
    assert flight.latest()["z_m"] < 0.05
    wait_for("MAVSDK sees it disarmed", lambda: not flight.telemetry.armed(), 2.0)
    modes = flight.seen_modes()
    expected = ([FlightMode.TAKEOFF, FlightMode.HOLD, FlightMode.OFFBOARD, FlightMode.HOLD,
                 FlightMode.LAND] if flight.autopilot == "px4"
                else [FlightMode.OFFBOARD, FlightMode.HOLD, FlightMode.LAND])
    assert [m for m in modes if m in expected] == expected, modes
