"""A MAVLink vehicle for tests, written with plain pymavlink frames over a real UDP socket.

It sends heartbeats and telemetry, answers COMMAND_LONG by a per-command policy, advertises
a camera stream when asked, and records everything the ground station sent. Its `autopilot`
sets the wire behaviour it plays: GENERIC (the default: no modes), or ArduPilot / PX4, whose
mode numbers it reports in `custom_mode`, changes on MAV_CMD_DO_SET_MODE with their rules
written out here (ArduCopter takes off in GUIDED only; PX4 holds in AUTO.LOITER after a
take-off and enters OFFBOARD only while setpoints stream), and AUTOPILOT_VERSION.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import enable_signing

Policy = Literal["accept", "deny", "silent", "in_progress", "unsupported"]

CAMERA_COMPID = mavlink.MAV_COMP_ID_CAMERA
# The modes the peer's rules name, written out from the autopilots' tables (not our modes.py).
ARDUCOPTER_GUIDED, ARDUCOPTER_LOITER, ARDUCOPTER_LAND, ARDUCOPTER_STABILIZE = 4, 5, 9, 0
PX4_OFFBOARD = 6 << 16
PX4_POSCTL = 3 << 16
PX4_HOLD = 4 << 16 | 3 << 24  # AUTO.LOITER
PX4_LAND = 4 << 16 | 6 << 24  # AUTO.LAND


@dataclass
class VehicleState:
    """What the peer reports, in MAVLink's own conventions (NED, FRD, degrees where it says)."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_ned_rad: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    vn_mps: float = 0.0
    ve_mps: float = 0.0
    vd_mps: float = 0.0
    battery_pct: int = 80
    armed: bool = False
    landed_state: int = mavlink.MAV_LANDED_STATE_ON_GROUND
    custom_mode: int = 0


@dataclass
class Received:
    """Everything the ground station sent, decoded by pymavlink."""

    heartbeats: list[Any] = field(default_factory=list)
    manual_controls: list[Any] = field(default_factory=list)
    command_longs: list[Any] = field(default_factory=list)
    setpoints: list[Any] = field(default_factory=list)  # SET_POSITION_TARGET_LOCAL_NED
    visions: list[Any] = field(default_factory=list)  # VISION_POSITION_ESTIMATE
    others: list[Any] = field(default_factory=list)


class _Protocol(asyncio.DatagramProtocol):
    def __init__(self, peer: MavlinkPeer) -> None:
        self.peer = peer

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self.peer._receive(data, addr)


class MavlinkPeer:
    """The vehicle end. `gcs_addr` given: send to it (the GCS listens); else listen."""

    def __init__(self, *, gcs_addr: tuple[str, int] | None = None, sysid: int = 1,
                 compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1,
                 autopilot: int = mavlink.MAV_AUTOPILOT_GENERIC,
                 heartbeat_period_s: float = 0.2, telemetry_period_s: float = 0.02) -> None:
        self.gcs_addr = gcs_addr
        self.state = VehicleState()
        self.received = Received()
        self.policies: dict[int, Policy] = {}
        self.video_uri = ""
        self.silent = False
        self.datagrams_sent = 0
        self.send_telemetry = True
        self.heartbeat_period_s = heartbeat_period_s
        self.telemetry_period_s = telemetry_period_s
        self.on_command: Callable[[Any], None] | None = None
        self.velocity_message: Literal["local_position", "optical_flow"] = "local_position"
        # AUTOPILOT_VERSION.capabilities (None: never answers the request)
        self.capabilities: int | None = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
        self.mode_changes: list[int] = []  # custom_mode after each accepted DO_SET_MODE
        self._boot_s = 0.0
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._camera = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=CAMERA_COMPID)
        self._parser = mavlink.MAVLink(None)
        self._autopilot = autopilot
        self._transport: asyncio.DatagramTransport | None = None
        self._tasks: list[asyncio.Task[None]] = []

    @property
    def port(self) -> int:
        assert self._transport is not None
        return int(self._transport.get_extra_info("sockname")[1])

    async def __aenter__(self) -> MavlinkPeer:
        loop = asyncio.get_running_loop()
        self._boot_s = loop.time() - 100.0  # the vehicle's clock reads 100 s at the start
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: _Protocol(self), local_addr=("127.0.0.1", 0))
        self._tasks = [loop.create_task(self._heartbeats()), loop.create_task(self._stream())]
        return self

    async def __aexit__(self, *exc: object) -> None:
        for task in self._tasks:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        assert self._transport is not None
        self._transport.close()

    # ---- sending ------------------------------------------------------------------------

    def sign_with(self, key: bytes, timestamp: int) -> None:
        """Sign everything sent from now on (the camera's frames too)."""
        for mav in (self._mav, self._camera):
            enable_signing(mav, key, timestamp)

    def send_raw(self, data: bytes) -> None:
        """Put bytes on the wire as they are (for fuzzing)."""
        if self._transport is not None and self.gcs_addr is not None:
            self._transport.sendto(data, self.gcs_addr)
            self.datagrams_sent += 1

    def pack(self, message: Any, mav: Any = None) -> bytes:
        mav = mav or self._mav
        frame = bytes(message.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        return frame

    def send(self, message: Any, mav: Any = None) -> None:
        if not self.silent:
            self.send_raw(self.pack(message, mav))

    def heartbeat_message(self) -> Any:
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.state.armed:
            base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        return self._mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, self._autopilot, base_mode,
                                          self.state.custom_mode, mavlink.MAV_STATE_ACTIVE)

    def set_mode_now(self, custom_mode: int) -> None:
        """A mode change on the vehicle's side (a pilot's switch), shown at once."""
        self.state.custom_mode = custom_mode
        self.send(self.heartbeat_message())

    def vehicle_s(self) -> float:
        """The vehicle's own clock (time since boot), as in time_boot_ms."""
        return asyncio.get_running_loop().time() - self._boot_s

    def send_telemetry_now(self) -> None:
        s = self.state
        t_s = self.vehicle_s()
        self.send(self._mav.attitude_encode(round(t_s * 1000), s.roll_rad, s.pitch_rad,
                                            s.yaw_ned_rad, 0, 0, 0))
        if self.velocity_message == "local_position":
            self.send(self._mav.local_position_ned_encode(round(t_s * 1000), s.north_m, s.east_m,
                                                          s.down_m, s.vn_mps, s.ve_mps, s.vd_mps))
            return
        forward = s.vn_mps * math.cos(s.yaw_ned_rad) + s.ve_mps * math.sin(s.yaw_ned_rad)
        right = -s.vn_mps * math.sin(s.yaw_ned_rad) + s.ve_mps * math.cos(s.yaw_ned_rad)
        self.send(self._mav.optical_flow_encode(round(t_s * 1e6), 0, 0, 0, forward, right, 255,
                                                -s.down_m))

    def send_status_now(self) -> None:
        s = self.state
        self.send(self._mav.sys_status_encode(0, 0, 0, 0, 11000, -1, s.battery_pct,
                                              0, 0, 0, 0, 0, 0))
        self.send(self._mav.extended_sys_state_encode(0, s.landed_state))

    def send_obstacles(self, distances_cm: list[int], *, increment_deg: float,
                       angle_offset_deg: float = 0.0, min_cm: int = 10, max_cm: int = 500,
                       frame: int = mavlink.MAV_FRAME_BODY_FRD, time_usec: int = 0) -> None:
        padded = distances_cm + [65535] * (72 - len(distances_cm))
        self.send(self._mav.obstacle_distance_encode(
            time_usec, mavlink.MAV_DISTANCE_SENSOR_LASER, padded, 0, min_cm, max_cm, increment_deg,
            angle_offset_deg, frame))

    async def _heartbeats(self) -> None:
        while True:
            self.send(self.heartbeat_message())
            await asyncio.sleep(self.heartbeat_period_s)

    async def _stream(self) -> None:
        ticks = 0
        while True:
            if self.send_telemetry:
                self.send_telemetry_now()
                if ticks % 10 == 0:
                    self.send_status_now()
            ticks += 1
            await asyncio.sleep(self.telemetry_period_s)

    # ---- receiving ----------------------------------------------------------------------

    def _receive(self, data: bytes, addr: Any) -> None:
        if self.gcs_addr is None:
            self.gcs_addr = addr  # the GCS connected to us: answer it
        for message in self._parser.parse_buffer(data) or []:
            kind = message.get_type()
            if kind == "HEARTBEAT":
                self.received.heartbeats.append(message)
            elif kind == "MANUAL_CONTROL":
                self.received.manual_controls.append(message)
            elif kind == "COMMAND_LONG":
                self.received.command_longs.append(message)
                self._answer(message)
            elif kind == "SET_POSITION_TARGET_LOCAL_NED":
                self.received.setpoints.append((asyncio.get_running_loop().time(), message))
            elif kind == "VISION_POSITION_ESTIMATE":
                self.received.visions.append(message)
            else:
                self.received.others.append(message)

    def commands(self, command: int) -> list[Any]:
        return [m for m in self.received.command_longs if m.command == command]

    def _answer(self, cmd: Any) -> None:
        if cmd.command == mavlink.MAV_CMD_REQUEST_MESSAGE:
            wanted = int(cmd.param1)
            if wanted == mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION and self.video_uri:
                self.send(self._camera.video_stream_information_encode(
                    1, 1, mavlink.VIDEO_STREAM_TYPE_TCP_MPEG, 0, 30.0, 320, 240, 0, 0, 64,
                    b"bottom", self.video_uri.encode(), 0, 0), self._camera)
            elif (wanted == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                  and self.capabilities is not None):
                self._ack(cmd, mavlink.MAV_RESULT_ACCEPTED)
                self.send(self._mav.autopilot_version_encode(
                    self.capabilities, 0x04050000, 0, 0, 0, bytes(8), bytes(8), bytes(8), 0, 0,
                    1, bytes(18)))
            return
        policy = self.policies.get(cmd.command, "accept")
        if policy == "silent" or self.silent:
            return

        def ack(result: int) -> None:
            self._ack(cmd, result)

        if policy == "deny":
            self.send(self._mav.statustext_encode(mavlink.MAV_SEVERITY_WARNING,
                                                  b"PreArm: test says no", 0, 0))
            ack(mavlink.MAV_RESULT_DENIED)
        elif policy == "unsupported":
            ack(mavlink.MAV_RESULT_UNSUPPORTED)
        elif (refusal := self._refusal(cmd)) is not None:
            ack(refusal)
        elif policy == "in_progress":
            ack(mavlink.MAV_RESULT_IN_PROGRESS)
            asyncio.get_running_loop().call_later(0.3, self._accept, cmd, ack)
        else:
            self._accept(cmd, ack)

    def _ack(self, cmd: Any, result: int) -> None:
        self.send(self._mav.command_ack_encode(cmd.command, result, 0, 0, cmd.get_srcSystem(),
                                               cmd.get_srcComponent()))

    def _refusal(self, cmd: Any) -> int | None:
        """The autopilot's own rules: a MAV_RESULT refusing `cmd`, or None."""
        if (self._autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
                and cmd.command == mavlink.MAV_CMD_NAV_TAKEOFF
                and self.state.custom_mode != ARDUCOPTER_GUIDED):
            return int(mavlink.MAV_RESULT_DENIED)  # ArduCopter takes off in GUIDED-like modes only
        if (self._autopilot == mavlink.MAV_AUTOPILOT_PX4
                and cmd.command == mavlink.MAV_CMD_DO_SET_MODE
                and self._mode_of(cmd) == PX4_OFFBOARD and not self._setpoints_streaming()):
            return int(mavlink.MAV_RESULT_TEMPORARILY_REJECTED)  # OFFBOARD needs setpoints first
        return None

    def _setpoints_streaming(self) -> bool:
        """PX4's rule: setpoints above 2 Hz for the last second."""
        now = asyncio.get_running_loop().time()
        return sum(1 for t, _ in self.received.setpoints if now - t <= 1.0) > 2

    def _mode_of(self, cmd: Any) -> int:
        """DO_SET_MODE's custom_mode: ArduPilot's number in param2, PX4's main and sub mode
        in param2 and param3."""
        if self._autopilot == mavlink.MAV_AUTOPILOT_PX4:
            return int(cmd.param2) << 16 | int(cmd.param3) << 24
        return int(cmd.param2)

    def _accept(self, cmd: Any, ack: Callable[[int], None]) -> None:
        s = self.state
        if cmd.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            s.armed = cmd.param1 == 1
        elif cmd.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            s.landed_state, s.down_m = mavlink.MAV_LANDED_STATE_IN_AIR, -cmd.param7
            if self._autopilot == mavlink.MAV_AUTOPILOT_PX4:
                s.custom_mode = PX4_HOLD  # climbs in AUTO.TAKEOFF, then holds
        elif cmd.command == mavlink.MAV_CMD_NAV_LAND:
            s.landed_state, s.down_m = mavlink.MAV_LANDED_STATE_ON_GROUND, 0.0
        elif cmd.command == mavlink.MAV_CMD_DO_SET_MODE:
            s.custom_mode = self._mode_of(cmd)
            self.mode_changes.append(s.custom_mode)
            if s.custom_mode in (ARDUCOPTER_LAND, PX4_LAND):
                s.landed_state, s.down_m = mavlink.MAV_LANDED_STATE_ON_GROUND, 0.0
        if self.on_command is not None:
            self.on_command(cmd)
        ack(mavlink.MAV_RESULT_ACCEPTED)
        if cmd.command in (mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LAND,
                           mavlink.MAV_CMD_DO_SET_MODE):
            self.send_status_now()
            self.send(self.heartbeat_message())


def manual_control_as_body(message: Any) -> tuple[float, float, float, float]:
    """MANUAL_CONTROL back to (forward, left, up, yaw_ccw), written out here on purpose
    (not with the codec) so the test checks the codec's signs."""
    return message.x / 1000, -message.y / 1000, message.z / 1000, -message.r / 1000


def ned_velocity(forward: float, left: float, yaw_room_rad: float) -> tuple[float, float]:
    """(north, east) velocity of a heading-frame velocity; room +x = north, +y = west."""
    vx_room = forward * math.cos(yaw_room_rad) - left * math.sin(yaw_room_rad)
    vy_room = forward * math.sin(yaw_room_rad) + left * math.cos(yaw_room_rad)
    return vx_room, -vy_room
