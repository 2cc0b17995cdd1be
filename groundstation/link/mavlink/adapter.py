"""MAVLink over UDP: the `DroneLink` adapter for a MAVLink vehicle or `python -m sim_bridge`.

It owns an asyncio datagram endpoint (pymavlink's blocking connection classes stay out) and
uses `mavlink_codec` for every byte. What it does, with the defaults of `MavlinkParams`:
- URIs: `mavlink+udp://HOST:PORT` listens on HOST:PORT and answers whoever talks (the usual
  ground-station side: vehicles and SITL send to 14550); `mavlink+udp://HOST:PORT?mode=connect`
  sends to HOST:PORT from an ephemeral port. Any `MavlinkParams` field may follow in the
  query (`?mode=connect&gcs_sysid=250&video_uri=http://...`). See docs/link.md.
- a GCS heartbeat at 1 Hz (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, sysid 255) while open;
- the vehicle is the first system whose heartbeat has autopilot != MAV_AUTOPILOT_INVALID;
  entering the context waits for it at most `connect_timeout_s`, then raises
  `LinkTimeoutError` saying what was (not) heard;
- link loss after `link_loss_s` without a vehicle heartbeat (`connected` turns False);
- COMMAND_LONG with COMMAND_ACK: `command_attempts` tries of `command_ack_timeout_s`, the
  `confirmation` field counting re-sends; MAV_RESULT_IN_PROGRESS waits up to
  `command_in_progress_s` for the final answer; a refusal is `CommandDeniedError` naming
  the MAV_RESULT (and the vehicle's last STATUSTEXT);
- SET_MESSAGE_INTERVAL for the telemetry it reads, MAV_CMD_REQUEST_MESSAGE for the camera's
  VIDEO_STREAM_INFORMATION, whose URI feeds the MJPEG reader;
- MANUAL_CONTROL for motion commands, OBSTACLE_DISTANCE to range sweeps;
- a .tlog of every valid frame, both directions, when given a path.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import socket
import time
import typing
from collections import deque
from collections.abc import AsyncIterator, Coroutine, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Self
from urllib.parse import parse_qsl, urlsplit

from pymavlink.dialects.v20 import common as mavlink

from groundstation.config import build, require
from groundstation.errors import (
    CommandDeniedError,
    ConfigError,
    InputError,
    LinkError,
    LinkTimeoutError,
)
from groundstation.link.latest import (
    DatagramCallbacks,
    EventLoopClock,
    Latest,
    cancel_and_wait,
    wait_for_flight_state,
)
from groundstation.link.mavlink.codec import (
    MavlinkCodec,
    RxFrame,
    TelemetryAssembler,
    ZMode,
    command_name,
    is_vehicle_heartbeat,
    range_reading,
    result_name,
)
from groundstation.link.mjpeg import JpegPart, MjpegParams, MjpegReader, StampClock
from groundstation.link.tlog import TlogWriter
from groundstation.types import CameraFrame, Command, FlightState, RangeReading, Telemetry

log = logging.getLogger(__name__)

SCHEME = "mavlink+udp"
DEFAULT_PORT = 14550
FORCE_DISARM = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in flight
STATUSTEXT_RECENT_S = 5.0  # a STATUSTEXT this recent explains a refusal

Params7 = tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class MavlinkParams:
    """MAVLink link settings; defaults from ../shared/spec/mavlink-notes.md."""

    gcs_sysid: int = 255  # ArduPilot treats 255 as its GCS
    gcs_compid: int = mavlink.MAV_COMP_ID_MISSIONPLANNER
    heartbeat_period_s: float = 1.0
    link_loss_s: float = 3.5  # QGroundControl's figure
    connect_timeout_s: float = 10.0
    command_ack_timeout_s: float = 1.0  # one try
    command_attempts: int = 3
    command_in_progress_s: float = 5.0  # after MAV_RESULT_IN_PROGRESS
    telemetry_rate_hz: float = 30.0  # ATTITUDE, LOCAL_POSITION_NED, OPTICAL_FLOW
    status_rate_hz: float = 2.0  # SYS_STATUS, EXTENDED_SYS_STATE
    obstacle_rate_hz: float = 10.0  # OBSTACLE_DISTANCE
    takeoff_altitude_m: float = 1.0
    flying_altitude_m: float = 0.3  # "flying" without EXTENDED_SYS_STATE
    z_mode: ZMode = "signed"  # MANUAL_CONTROL z, see mavlink_codec.ZMode
    video_uri: str = ""  # overrides the camera's VIDEO_STREAM_INFORMATION
    video_request_period_s: float = 1.0
    video_request_attempts: int = 5
    receive_buffer_bytes: int = 1 << 20
    mjpeg: MjpegParams = field(default_factory=MjpegParams)

    def __post_init__(self) -> None:
        for key in ("gcs_sysid", "gcs_compid"):
            require(1 <= getattr(self, key) <= 255, key, "must be in 1..255")
        for key in ("heartbeat_period_s", "link_loss_s", "connect_timeout_s",
                    "command_ack_timeout_s", "command_in_progress_s", "telemetry_rate_hz",
                    "status_rate_hz", "obstacle_rate_hz", "takeoff_altitude_m",
                    "video_request_period_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        require(self.command_attempts >= 1, "command_attempts", "must be at least 1")
        require(self.video_request_attempts >= 0, "video_request_attempts",
                "must not be negative")
        require(self.flying_altitude_m >= 0, "flying_altitude_m", "must not be negative")
        require(self.receive_buffer_bytes > 0, "receive_buffer_bytes", "must be positive")
        require(self.link_loss_s > self.heartbeat_period_s, "link_loss_s",
                "must be longer than heartbeat_period_s")


@dataclass(frozen=True, slots=True)
class MavlinkEndpoint:
    """Where the link's socket listens, or where it sends to."""

    mode: Literal["listen", "connect"]
    host: str
    port: int

    def describe(self) -> str:
        verb = "listening on" if self.mode == "listen" else "sending to"
        return f"{verb} udp {self.host}:{self.port}"


def parse_uri(uri: str, base: MavlinkParams | None = None,
              ) -> tuple[MavlinkEndpoint, MavlinkParams]:
    """Split a `mavlink+udp://HOST:PORT?mode=...&key=value` URI (see the module note)."""
    parts = urlsplit(uri)
    if parts.scheme != SCHEME:
        raise InputError(f"{uri!r}: not a {SCHEME}:// URI")
    try:
        port = parts.port or DEFAULT_PORT
    except ValueError:
        raise InputError(f"{uri!r}: the port must be a number in 0..65535") from None
    query = dict(parse_qsl(parts.query, keep_blank_values=True))
    mode = query.pop("mode", "listen")
    if mode not in ("listen", "connect"):
        raise InputError(f"{uri!r}: mode must be listen or connect, got {mode!r}")
    host = parts.hostname or "127.0.0.1"
    params = build(MavlinkParams, _typed_query(query, uri), source=uri, where="link URI",
                   base=base or MavlinkParams())
    return MavlinkEndpoint(typing.cast(Literal["listen", "connect"], mode), host, port), params


def _typed_query(query: Mapping[str, str], uri: str) -> dict[str, object]:
    """URI query strings typed after the MavlinkParams fields they name."""
    hints = typing.get_type_hints(MavlinkParams)
    typed: dict[str, object] = {}
    for key, text in query.items():
        hint = hints.get(key)
        try:
            if hint is int:
                typed[key] = int(text)
            elif hint is float:
                typed[key] = float(text)
            else:
                typed[key] = text  # strings and literals; build() checks the rest
        except ValueError:
            raise ConfigError(f"{uri}: [link URI] {key}: not a number: {text!r}") from None
    return typed


@dataclass(slots=True)
class LinkCounters:
    heartbeats_sent: int = 0
    tx_no_peer: int = 0  # nothing to send to yet (listen mode before anyone talked)
    tx_socket_errors: int = 0
    rx_before_vehicle: int = 0  # valid frames before a vehicle heartbeat
    rx_other_system: int = 0  # valid frames from another system id
    rx_other_component: int = 0  # telemetry from a component that is not the autopilot
    ack_unsolicited: int = 0  # COMMAND_ACK nobody waited for (or for another GCS)
    link_lost: int = 0
    link_restored: int = 0
    rate_requests_failed: int = 0
    video_uri_ignored: int = 0  # advertised camera URIs not used (unusable, or a change)
    telemetry_samples: int = 0
    range_sweeps: int = 0
    commands_sent: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, slots=True)
class _Vehicle:
    sysid: int
    compid: int


class MavlinkUdpLink:
    """`DroneLink` over MAVLink/UDP. Use `async with MavlinkUdpLink.from_uri(uri) as link:`."""

    def __init__(self, endpoint: MavlinkEndpoint, params: MavlinkParams | None = None, *,
                 tlog_path: str | Path | None = None) -> None:
        self.endpoint = endpoint
        self.params = params or MavlinkParams()
        self._tlog_path = tlog_path
        p = self.params
        self._codec = MavlinkCodec(sysid=p.gcs_sysid, compid=p.gcs_compid)
        self._assembler = TelemetryAssembler(flying_altitude_m=p.flying_altitude_m)
        self._counters = LinkCounters()
        self._clock = EventLoopClock()
        self._telemetry: Latest[Telemetry] = Latest()
        self._parts: Latest[JpegPart] = Latest()
        self._ranges: Latest[RangeReading] = Latest()
        self._camera: MjpegReader | None = None
        self._stamps = StampClock(max_age_s=p.mjpeg.max_timestamp_age_s)
        self._camera_known = asyncio.Event()
        self._vehicle: _Vehicle | None = None
        self._vehicle_seen = asyncio.Event()
        self._systems_heard: set[int] = set()
        self._last_heartbeat_s = -math.inf
        self._connected = False
        self._peer: Any = None
        self._transport: asyncio.DatagramTransport | None = None
        self._tlog: TlogWriter | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._acks: dict[int, asyncio.Queue[Any]] = {}
        self._command_locks: dict[int, asyncio.Lock] = {}
        self._statustext: deque[tuple[float, str]] = deque(maxlen=8)

    @classmethod
    def from_uri(cls, uri: str, params: MavlinkParams | None = None, *,
                 tlog_path: str | Path | None = None) -> MavlinkUdpLink:
        endpoint, merged = parse_uri(uri, params)
        return cls(endpoint, merged, tlog_path=tlog_path)

    # ---- the DroneLink port -------------------------------------------------------------

    async def __aenter__(self) -> Self:
        await self._open()
        try:
            async with asyncio.timeout(self.params.connect_timeout_s):
                await self._vehicle_seen.wait()
        except TimeoutError:
            report = self._silence_report()
            await self._close()
            raise LinkTimeoutError(report) from None
        except BaseException:
            await self._close()
            raise
        self._spawn(self._configure_vehicle(), "configure")
        self._spawn(self._run_camera(), "camera")
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self._close()

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self._telemetry.stream()

    async def frames(self) -> AsyncIterator[CameraFrame]:
        async for part in self._parts.stream():
            assert self._camera is not None  # parts come only from the camera reader
            frame = self._camera.decode_part(part)
            if frame is not None:
                yield frame

    def ranges(self) -> AsyncIterator[RangeReading]:
        return self._ranges.stream()

    def send_command(self, cmd: Command) -> None:
        if self._vehicle is None:
            self._counters.tx_no_peer += 1
            return
        self._send(self._codec.manual_control(cmd, self._vehicle.sysid, z_mode=self.params.z_mode))
        self._counters.commands_sent += 1

    async def takeoff(self, *, timeout: float) -> None:
        deadline = self._deadline(timeout)
        if not self._assembler.armed:
            await self._arm_disarm(1.0, 0.0, deadline)
        await self._command(mavlink.MAV_CMD_NAV_TAKEOFF,
                            (0, 0, 0, self._yaw_deg(), 0, 0, self.params.takeoff_altitude_m),
                            deadline=deadline)
        await wait_for_flight_state(self._telemetry, FlightState.FLYING, action="take-off",
                                    clock=self._clock, deadline_s=deadline)

    async def land(self, *, timeout: float) -> None:
        deadline = self._deadline(timeout)
        await self._command(mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, self._yaw_deg(), 0, 0, 0),
                            deadline=deadline)
        await wait_for_flight_state(self._telemetry, FlightState.LANDED, action="landing",
                                    clock=self._clock, deadline_s=deadline)

    async def emergency(self, *, timeout: float) -> None:
        await self._arm_disarm(0.0, FORCE_DISARM, self._deadline(timeout))

    async def arm(self, *, timeout: float) -> None:
        """Arm the motors (take-off does this itself when needed)."""
        await self._arm_disarm(1.0, 0.0, self._deadline(timeout))

    async def disarm(self, *, timeout: float) -> None:
        """Disarm the motors; the vehicle refuses while flying (use `emergency` for that)."""
        await self._arm_disarm(0.0, 0.0, self._deadline(timeout))

    async def _arm_disarm(self, arm: float, force: float, deadline: float) -> None:
        await self._command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (arm, force, 0, 0, 0, 0, 0),
                            deadline=deadline)

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def counters(self) -> Mapping[str, int]:
        merged = self._codec.counters.as_dict() | self._counters.as_dict()
        merged |= {
            "telemetry_overwritten": self._telemetry.overwritten,
            "frames_overwritten": self._parts.overwritten,
            "ranges_overwritten": self._ranges.overwritten,
        }
        if self._camera is not None:
            merged |= self._camera.counters.as_dict()
        return merged

    @property
    def video_uri(self) -> str:
        """The camera stream in use ('' until the vehicle advertised one)."""
        return self._camera.url if self._camera is not None else ""

    # ---- commands -----------------------------------------------------------------------

    def _deadline(self, timeout: float) -> float:
        return self._clock.now_s() + timeout

    async def command_long(self, command: int, params: Params7, *, timeout: float) -> None:
        """Send any COMMAND_LONG to the autopilot and wait for its ACCEPTED answer."""
        await self._command(command, params, deadline=self._deadline(timeout))

    async def _command(self, command: int, params: Params7, *, deadline: float) -> None:
        vehicle = self._vehicle
        if vehicle is None:
            raise LinkError(f"{command_name(command)}: no vehicle connected")
        name = command_name(command)
        lock = self._command_locks.setdefault(command, asyncio.Lock())
        try:
            async with asyncio.timeout_at(deadline):
                async with lock:  # one of each command in flight: ACKs carry only the id
                    acks: asyncio.Queue[Any] = asyncio.Queue()
                    self._acks[command] = acks
                    try:
                        ack = await self._send_until_answered(command, params, vehicle, acks)
                    finally:
                        del self._acks[command]
        except TimeoutError:
            raise LinkTimeoutError(f"{name}: no final COMMAND_ACK in time") from None
        if ack is None:
            p = self.params
            raise LinkTimeoutError(
                f"{name}: no COMMAND_ACK after {p.command_attempts} tries of "
                f"{p.command_ack_timeout_s:g} s ({self.endpoint.describe()})")
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            raise CommandDeniedError(f"{name} refused by the vehicle: {result_name(ack.result)}"
                                     + self._recent_statustext())

    async def _send_until_answered(self, command: int, params: Params7, vehicle: _Vehicle,
                                   acks: asyncio.Queue[Any]) -> Any:
        """The final ACK, or None when no try was answered."""
        p = self.params
        for confirmation in range(p.command_attempts):
            self._send(self._codec.command_long(vehicle.sysid, vehicle.compid, command, params,
                                                confirmation))
            try:
                async with asyncio.timeout(p.command_ack_timeout_s):
                    ack = await acks.get()
            except TimeoutError:
                continue
            while ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                try:
                    async with asyncio.timeout(p.command_in_progress_s):
                        ack = await acks.get()
                except TimeoutError:
                    raise LinkTimeoutError(
                        f"{command_name(command)}: in progress, then no final COMMAND_ACK "
                        f"within {p.command_in_progress_s:g} s") from None
            return ack
        return None

    def _yaw_deg(self) -> float:
        yaw = self._assembler.yaw_ned_rad
        return 0.0 if yaw is None else math.degrees(yaw)

    def _recent_statustext(self) -> str:
        now = time.monotonic()
        recent = [text for t, text in self._statustext if now - t <= STATUSTEXT_RECENT_S]
        return f" (vehicle said: {recent[-1]!r})" if recent else ""

    # ---- background work ----------------------------------------------------------------

    def _spawn(self, coro: Coroutine[Any, Any, None], name: str) -> None:
        task = asyncio.get_running_loop().create_task(coro, name=f"mavlink-{name}")
        task.add_done_callback(_log_crash)
        self._tasks.append(task)

    async def _heartbeats(self) -> None:
        loop = asyncio.get_running_loop()
        next_s = loop.time()
        while True:
            self._send(self._codec.heartbeat())
            self._counters.heartbeats_sent += 1
            next_s += self.params.heartbeat_period_s
            await asyncio.sleep(max(0.0, next_s - loop.time()))

    async def _watchdog(self) -> None:
        loop = asyncio.get_running_loop()
        period_s = min(0.1, self.params.link_loss_s / 4)  # also the .tlog flush period
        while True:
            await asyncio.sleep(period_s)
            silent_s = loop.time() - self._last_heartbeat_s
            if self._connected and silent_s > self.params.link_loss_s:
                self._connected = False
                self._counters.link_lost += 1
                log.warning("MAVLink vehicle %d silent for %.1f s: link lost",
                            self._vehicle.sysid if self._vehicle else 0, silent_s)
            if self._tlog is not None:
                self._tlog.flush(time.time())

    async def _configure_vehicle(self) -> None:
        """Ask for the message rates the ground station needs, then for the camera stream."""
        p = self.params
        rates = (
            (mavlink.MAVLINK_MSG_ID_ATTITUDE, p.telemetry_rate_hz),
            (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, p.telemetry_rate_hz),
            (mavlink.MAVLINK_MSG_ID_OPTICAL_FLOW, p.telemetry_rate_hz),
            (mavlink.MAVLINK_MSG_ID_SYS_STATUS, p.status_rate_hz),
            (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, p.status_rate_hz),
            (mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE, p.obstacle_rate_hz),
        )
        budget_s = p.command_attempts * p.command_ack_timeout_s + p.command_in_progress_s
        for msg_id, rate_hz in rates:
            try:
                await self.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                        (msg_id, 1e6 / rate_hz, 0, 0, 0, 0, 0), timeout=budget_s)
            except CommandDeniedError as exc:  # a vehicle without that message says so
                self._counters.rate_requests_failed += 1
                log.info("message rate for id %d not set: %s", msg_id, exc)
            except LinkTimeoutError as exc:
                self._counters.rate_requests_failed += 1
                log.warning("message rate for id %d not set: %s", msg_id, exc)
        if p.video_uri:
            self._use_camera(p.video_uri)
            return
        for _ in range(p.video_request_attempts):
            if self._vehicle is not None:
                # Broadcast to every component: the camera may be one of its own.
                self._send(self._codec.command_long(
                    self._vehicle.sysid, 0, mavlink.MAV_CMD_REQUEST_MESSAGE,
                    (mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION, 0, 0, 0, 0, 0, 0), 0))
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(p.video_request_period_s):
                    await self._camera_known.wait()
                    return
        if not self._camera_known.is_set():
            log.warning("the vehicle advertises no camera stream (VIDEO_STREAM_INFORMATION); "
                        "no frames until one appears (or give video_uri= in the link URI)")

    async def _run_camera(self) -> None:
        await self._camera_known.wait()
        assert self._camera is not None
        await self._camera.run()

    def _use_camera(self, uri: str) -> None:
        """Read the first usable stream the vehicle advertises; later changes are counted."""
        if not uri or (self._camera is not None and uri == self._camera.url):
            return
        if self._camera is not None:
            self._counters.video_uri_ignored += 1
            if self._counters.video_uri_ignored == 1:
                log.warning("camera stream changed to %r; keeping %s", uri, self._camera.url)
            return
        try:
            self._camera = MjpegReader(uri, self._parts.put, self.params.mjpeg, self._stamps)
        except InputError as exc:
            self._counters.video_uri_ignored += 1
            if self._counters.video_uri_ignored == 1:
                log.warning("camera stream not usable: %s", exc)
            return
        self._camera_known.set()

    # ---- the socket ---------------------------------------------------------------------

    async def _open(self) -> None:
        loop = asyncio.get_running_loop()
        ep = self.endpoint
        try:
            if ep.mode == "connect":
                infos = await loop.getaddrinfo(ep.host, ep.port, family=socket.AF_INET,
                                               type=socket.SOCK_DGRAM)
                self._peer = infos[0][4]
                local: tuple[str, int] = ("127.0.0.1" if self._peer[0].startswith("127.")
                                          else "0.0.0.0", 0)
            else:
                local = (ep.host, ep.port)
            transport, _ = await loop.create_datagram_endpoint(
                lambda: DatagramCallbacks(self._on_datagram, self._on_socket_error),
                local_addr=local, family=socket.AF_INET)
        except OSError as exc:
            raise LinkError(f"{SCHEME}: cannot open udp {ep.host}:{ep.port}: "
                            f"{exc.strerror or exc}") from None
        self._transport = transport
        sock = transport.get_extra_info("socket")
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.params.receive_buffer_bytes)
        if self._tlog_path is not None:
            self._tlog = TlogWriter(self._tlog_path)
        self._spawn(self._heartbeats(), "heartbeat")
        self._spawn(self._watchdog(), "watchdog")

    async def _close(self) -> None:
        await cancel_and_wait(self._tasks)
        self._tasks.clear()
        for mailbox in (self._telemetry, self._parts, self._ranges):
            mailbox.close()
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
        self._connected = False

    def _send(self, frame: bytes) -> None:
        if self._transport is None or self._peer is None:
            self._counters.tx_no_peer += 1
            return
        self._transport.sendto(frame, self._peer)
        if self._tlog is not None:
            self._tlog.write(frame, time.time())

    def _on_socket_error(self, exc: Exception) -> None:
        self._counters.tx_socket_errors += 1
        log.debug("socket error: %s", exc)

    def _on_datagram(self, data: bytes, addr: Any) -> None:
        tlog = self._tlog
        log_frame = None if tlog is None else (lambda raw: tlog.write(raw, time.time()))
        now_s = asyncio.get_running_loop().time()
        for frame in self._codec.decode_datagram(data, log_frame):
            self._route(frame, addr, now_s)

    def _route(self, frame: RxFrame, addr: Any, now_s: float) -> None:
        message = frame.message
        self._systems_heard.add(frame.sysid)
        if self._vehicle is None:
            if self.endpoint.mode == "listen" and self._peer is None:
                self._peer = addr  # answer whoever talks
            if not is_vehicle_heartbeat(message):
                self._counters.rx_before_vehicle += 1
                return
            self._vehicle = _Vehicle(frame.sysid, frame.compid)
            self._peer = addr
            log.info("MAVLink vehicle %d/%d at %s", frame.sysid, frame.compid, addr)
        vehicle = self._vehicle
        if frame.sysid != vehicle.sysid:
            self._counters.rx_other_system += 1
            return
        self._peer = addr  # follow the vehicle if its address changes
        kind = frame.msg_type
        if kind == "COMMAND_ACK":
            self._on_ack(message)
        elif kind == "VIDEO_STREAM_INFORMATION":
            self._use_camera(str(message.uri))
        elif kind == "STATUSTEXT":
            self._statustext.append((time.monotonic(), str(message.text)))
            log.info("vehicle: %s", message.text)
        elif kind == "OBSTACLE_DISTANCE":
            sweep = range_reading(message, time_s=now_s, yaw_ned_rad=self._assembler.yaw_ned_rad)
            if sweep is not None:
                self._counters.range_sweeps += 1
                self._ranges.put(sweep)
        elif frame.compid != vehicle.compid:
            self._counters.rx_other_component += 1  # e.g. a camera's own heartbeat
        else:
            if kind == "HEARTBEAT":
                self._on_vehicle_heartbeat(now_s)
            elif kind == "ATTITUDE":  # the vehicle's clock, for camera stamps
                self._stamps.observe(message.time_boot_ms / 1000.0, now_s)
            sample = self._assembler.update(message, now_s)
            if sample is not None:
                self._counters.telemetry_samples += 1
                self._telemetry.put(sample)

    def _on_vehicle_heartbeat(self, now_s: float) -> None:
        self._last_heartbeat_s = now_s
        if not self._connected:
            if self._vehicle_seen.is_set():
                self._counters.link_restored += 1
                log.warning("MAVLink vehicle heard again: link restored")
                self._spawn(self._configure_vehicle(), "reconfigure")
            self._connected = True
            self._vehicle_seen.set()

    def _on_ack(self, ack: Any) -> None:
        ours = ack.target_system in (0, self.params.gcs_sysid)
        waiting = self._acks.get(ack.command)
        if not ours or waiting is None:
            self._counters.ack_unsolicited += 1
            return
        waiting.put_nowait(ack)

    def _silence_report(self) -> str:
        p, c = self.params, self._codec.counters
        text = (f"no MAVLink vehicle heard within {p.connect_timeout_s:g} s "
                f"({self.endpoint.describe()})")
        if c.rx_datagrams == 0:
            hint = ("is the vehicle sending to this port?" if self.endpoint.mode == "listen"
                    else "is a vehicle listening there?")
            return f"{text}: nothing received; {hint}"
        if self._systems_heard:
            systems = ", ".join(str(s) for s in sorted(self._systems_heard))
            text += (f": valid MAVLink from system(s) {systems}, but no vehicle heartbeat "
                     "(autopilot other than MAV_AUTOPILOT_INVALID)")
        rejections = {k: v for k, v in c.as_dict().items() if k in c.REJECTIONS and v}
        if rejections:
            text += f"; {c.rx_datagrams} datagrams, rejected frames: {rejections}"
        return text


def _log_crash(task: asyncio.Task[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("%s stopped", task.get_name(), exc_info=task.exception())
