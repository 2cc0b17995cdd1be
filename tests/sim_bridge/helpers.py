"""Shared helpers: build a drone from a scenario file, talk MAVLink to it in memory."""

from __future__ import annotations

import socket
import time
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from groundstation.scenario import load_scenario
from sim_bridge.clock import LockstepClock
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import SimDrone, VehiclePhase
from sim_bridge.mavlink.firmware import MavlinkVehicle
from sim_bridge.protocols import VideoStream
from sim_bridge.runner import Runner


def make_drone(path: Path, *, seed: int | None = None, camera: bool = False) -> SimDrone:
    scenario = load_scenario(path)
    return SimDrone(scenario, sim_config_from_scenario(scenario), seed=seed, camera=camera)


# Read state through functions: mypy would otherwise keep an attribute narrowed by one
# assertion across the steps that change it.
def phase(sim: SimDrone) -> VehiclePhase:
    return sim.phase


def armed(sim: SimDrone) -> bool:
    return sim.armed


def colliding(sim: SimDrone) -> bool:
    return sim.truth.in_collision


def fly_to_hover(sim: SimDrone, until_s: float = 5.0) -> None:
    """Arm, take off and wait (lockstep) until flying at the take-off height."""
    assert sim.arm().verdict.value == "accepted"
    assert sim.takeoff().verdict.value == "accepted"
    sim.step_to(until_s)
    assert sim.phase.value == "flying", sim.events


class InProcessGcs:
    """A plain pymavlink client wired to a `MavlinkVehicle` in memory, on a lockstep clock.

    What the vehicle sends is decoded with a fresh pymavlink parser and kept with the
    vehicle time it was sent at; `send` hands the vehicle one encoded datagram.
    """

    ADDRESS = ("127.0.0.1", 14550)

    def __init__(self, sim: SimDrone, video: VideoStream | None = None,
                 autopilot: str | None = "generic") -> None:
        """`autopilot`: the vehicle's personality (None: the scenario's); the emulator's own
        tests fly `generic`."""
        self.sim = sim
        self.runner = Runner(sim)
        self.clock = LockstepClock()
        self.runner.use_lockstep(self.clock)
        self.received: list[tuple[float, Any]] = []
        self.vehicle = MavlinkVehicle(
            sim, send=self._capture, now=self.runner.sync, gcs=self.ADDRESS, video=video,
            autopilot=autopilot,
        )
        self.runner.add(self.vehicle)
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self._parser = mavlink.MAVLink(None)

    def _capture(self, frame: bytes, addr: tuple[str, int]) -> None:
        assert addr == self.ADDRESS
        message = self._parser.parse_char(frame)
        assert message is not None and message.get_type() != "BAD_DATA"
        self.received.append((self.sim.time_s, message))

    def send(self, message: Any) -> None:
        self.vehicle.receive_datagram(bytes(message.pack(self.mav)), self.ADDRESS)

    def heartbeat(self) -> None:
        self.send(
            self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        )

    def command(self, command: int, *params: float) -> int:
        """Send COMMAND_LONG; the result of the COMMAND_ACK it gets at once."""
        p = [*params, *[0.0] * (7 - len(params))]
        before = len(self.received)
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))
        acks = [m for _, m in self.received[before:] if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == command
        assert (acks[0].target_system, acks[0].target_component) == (255, 190)
        return int(acks[0].result)

    def stick(self, x: int = 0, y: int = 0, z: int = 0, r: int = 0) -> None:
        self.send(self.mav.manual_control_encode(1, x, y, z, r, 0))

    def advance(self, seconds: float) -> None:
        self.clock.advance_to(self.clock.now_s() + seconds)

    def of_type(self, kind: str, since_s: float = -1.0) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.received if m.get_type() == kind and t >= since_s]


VELOCITY_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


class AutopilotGcs(InProcessGcs):
    """An in-memory ground station for the ArduPilot / PX4 personalities: it also sends what
    the ground station's localization would, VISION_POSITION_ESTIMATE of the true pose in
    local NED (north = x, east = -y, down = -z) stamped with its capture time."""

    def __init__(self, sim: SimDrone, autopilot: str) -> None:
        super().__init__(sim, autopilot=autopilot)

    def fix(self) -> None:
        p = self.sim.pose
        self.send(self.mav.vision_position_estimate_encode(
            round(self.sim.time_s * 1e6), p.x_m, -p.y_m, -p.z_m, 0.0, 0.0, -p.yaw_rad))

    def velocity(self, vn: float, ve: float, vd: float = 0.0,
                 frame: int = mavlink.MAV_FRAME_LOCAL_NED) -> Any:
        return self.mav.set_position_target_local_ned_encode(
            0, 1, 1, frame, VELOCITY_ONLY, 0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0)

    def fly(self, seconds: float, *, setpoint: Any = None, fixes: bool = True,
            heartbeats: bool = True, period_s: float = 0.05,
            sticks: tuple[int, int, int, int] | None = None,
            record: list[tuple[float, Any]] | None = None) -> None:
        """Run `seconds` in `period_s` ticks; each tick a GCS heartbeat and a fix (unless told
        not to), the setpoint and sticks if given; `record` gets (time, true state)."""
        for _ in range(round(seconds / period_s)):
            if heartbeats:
                self.heartbeat()
            if fixes:
                self.fix()
            if setpoint is not None:
                self.send(setpoint)
            if sticks is not None:
                self.stick(*sticks)
            self.advance(period_s)
            if record is not None:
                record.append((self.sim.time_s, self.sim.state))

    def mode(self, custom_mode: int, sub_mode: int = 0) -> int:
        """MAV_CMD_DO_SET_MODE as MAVSDK sends it (ArduPilot: mode; PX4: main, sub)."""
        return self.command(mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode, sub_mode)

    def texts(self) -> list[str]:
        return [m.text for _, m in self.of_type("STATUSTEXT")]

    def mode_string(self) -> str:
        """The mode as pymavlink names it from the latest HEARTBEAT (sent on request)."""
        self.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HEARTBEAT)
        return str(mavutil.mode_string_v10(self.of_type("HEARTBEAT")[-1][1]))

    def takeoff_ardupilot(self, height_m: float = 1.0) -> None:
        """Origin, fixes, GUIDED, arm, take off, climb (lockstep)."""
        self.send(self.mav.set_gps_global_origin_encode(1, 0, 0, 0))
        self.fly(0.5)
        assert self.mode(4) == mavlink.MAV_RESULT_ACCEPTED, self.texts()
        assert self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0, self.texts()
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, height_m) == 0
        self.fly(6.0)
        assert self.sim.phase is VehiclePhase.FLYING

    def takeoff_px4(self, height_m: float = 1.0) -> None:
        """Fixes, arm, take off (AUTO.TAKEOFF), climb into Hold (lockstep)."""
        self.fly(0.5)
        assert self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0, self.texts()
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, height_m) == 0
        self.fly(6.0)
        assert self.sim.phase is VehiclePhase.FLYING


class UdpGcs:
    """A plain pymavlink client on a plain UDP socket (no ground-station code), in real time.

    It binds a free port (give it to the emulator as --mavlink-gcs), learns the vehicle's
    address from the first datagram, and while `pump` runs sends a GCS HEARTBEAT at 1 Hz and,
    when `stick` is set, MANUAL_CONTROL at 20 Hz.
    """

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = int(self.sock.getsockname()[1])
        self.vehicle: tuple[str, int] | None = None
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.received: list[tuple[float, Any]] = []  # (monotonic receive time, message)
        self.stick: tuple[int, int, int, int] | None = None
        self.heartbeats = True
        self.stick_sent_at: list[float] = []
        self._next_heartbeat = 0.0
        self._next_stick = 0.0

    def close(self) -> None:
        self.sock.close()

    def send_raw(self, data: bytes) -> None:
        assert self.vehicle is not None
        self.sock.sendto(data, self.vehicle)

    def send(self, message: Any) -> None:
        self.send_raw(bytes(message.pack(self.mav)))

    def pump(self, seconds: float, until: Any = None) -> Any:
        """Receive for `seconds` (sending as configured); the first message `until` accepts."""
        end = time.monotonic() + seconds
        while (now := time.monotonic()) < end:
            if self.vehicle is not None:
                if self.heartbeats and now >= self._next_heartbeat:
                    self.send(
                        self.mav.heartbeat_encode(
                            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0
                        )
                    )
                    self._next_heartbeat = now + 1.0
                if self.stick is not None and now >= self._next_stick:
                    self.send(self.mav.manual_control_encode(1, *self.stick, 0))
                    self.stick_sent_at.append(now)
                    self._next_stick = now + 0.05
            wake = min(end, self._next_heartbeat, self._next_stick if self.stick else end)
            self.sock.settimeout(max(0.001, wake - time.monotonic()))
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            self.vehicle = self.vehicle or addr
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            for message in parser.parse_buffer(data) or []:
                self.received.append((time.monotonic(), message))
                if until is not None and until(message):
                    return message
        return None

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG and the result of its COMMAND_ACK (within 3 s)."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))
        ack = self.pump(3.0, lambda m: m.get_type() == "COMMAND_ACK" and m.command == command)
        assert ack is not None, f"no COMMAND_ACK for {command}"
        return int(ack.result)

    def of_type(self, kind: str) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.received if m.get_type() == kind]
