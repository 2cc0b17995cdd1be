"""MAVLink over UDP: the `DroneLink` adapter for a MAVLink vehicle or `python -m sim_bridge`.

It owns an asyncio datagram endpoint (pymavlink's blocking connection classes stay out) and
uses `mavlink.codec` for every byte and `mavlink.telemetry` to assemble samples. What it
does, with the defaults of `MavlinkParams` (`mavlink.params`, which also parses the URI):
- a GCS heartbeat at 1 Hz (MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, sysid 255) while open;
- the vehicle is the first system whose heartbeat has autopilot != MAV_AUTOPILOT_INVALID;
  entering the context waits for it at most `connect_timeout_s`, then raises
  `LinkTimeoutError` saying what was (not) heard;
- once the vehicle is heard, its address and ids are fixed: frames claiming its system id
  from another address are counted `rx_other_address`, logged once per address and never
  answered; only after a link loss (`link_loss_s` without a vehicle heartbeat: `connected`
  turns False) may the same vehicle's heartbeat from a new address take over, logged and
  counted `vehicle_moved`;
- MAVLink 2 signing with `signing_key` (`mavlink.signing`): every frame signed, only frames
  signed with the key read (the codec's counters say why others were not), the timestamp
  persisted beside the key when the link closes;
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
import time
from collections import deque
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

from pymavlink.dialects.v20 import common as mavlink

from groundstation.errors import CommandDeniedError, InputError, LinkError, LinkTimeoutError
from groundstation.link.counters import LinkCounters, overwritten_counters
from groundstation.link.datagram import local_host_for, open_udp, resolve_ipv4
from groundstation.link.mavlink.codec import (
    MavlinkCodec,
    RxFrame,
    command_name,
    is_vehicle_heartbeat,
    result_name,
)
from groundstation.link.mavlink.params import SCHEME, MavlinkEndpoint, MavlinkParams, parse_uri
from groundstation.link.mavlink.signing import first_timestamp, load_key, save_timestamp
from groundstation.link.mavlink.telemetry import TelemetryAssembler, range_reading
from groundstation.link.mjpeg import JpegPart, MjpegReader
from groundstation.link.stamp_clock import StampClock
from groundstation.link.streams import MailboxStreams
from groundstation.link.tasks import LinkTasks
from groundstation.link.tlog import TlogWriter
from groundstation.link.waiting import EventLoopClock, connect_or_close, wait_for_flight_state
from groundstation.mailbox import Mailbox
from groundstation.types import CameraFrame, Command, FlightState

log = logging.getLogger(__name__)

FORCE_DISARM = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in flight
STATUSTEXT_RECENT_S = 5.0  # a STATUSTEXT this recent explains a refusal
MAX_REPORTED_ADDRESSES = 64  # impostor addresses logged by name; later ones only counted

Params7 = tuple[float, float, float, float, float, float, float]


@dataclass(slots=True)
class MavlinkLinkCounters(LinkCounters):
    heartbeats_sent: int = 0
    tx_no_peer: int = 0  # nothing to send to yet (listen mode before anyone talked)
    rx_before_vehicle: int = 0  # valid frames before a vehicle heartbeat
    rx_other_system: int = 0  # valid frames from another system id
    rx_other_component: int = 0  # telemetry from a component that is not the autopilot
    ack_unsolicited: int = 0  # COMMAND_ACK nobody waited for (or for another GCS)
    rate_requests_failed: int = 0
    video_uri_ignored: int = 0  # advertised camera URIs not used (unusable, or a change)
    rx_other_address: int = 0  # frames claiming the vehicle's system id from another address
    vehicle_moved: int = 0  # re-connections to the vehicle at a new address after link loss


@dataclass(frozen=True, slots=True)
class _Vehicle:
    sysid: int
    compid: int


class MavlinkUdpLink(MailboxStreams):
    """`DroneLink` over MAVLink/UDP. Use `async with MavlinkUdpLink.from_uri(uri) as link:`."""

    def __init__(self, endpoint: MavlinkEndpoint, params: MavlinkParams | None = None, *,
                 tlog_path: str | Path | None = None) -> None:
        super().__init__()
        self.endpoint = endpoint
        self.params = params or MavlinkParams()
        self._tlog_path = tlog_path
        p = self.params
        self._signing_key = load_key(p.signing_key) if p.signing_key else None
        self._codec = MavlinkCodec(
            sysid=p.gcs_sysid, compid=p.gcs_compid,
            signing_key=self._signing_key.secret if self._signing_key is not None else None,
            signing_timestamp=(first_timestamp(self._signing_key, time.time())
                               if self._signing_key is not None else 0))
        self._assembler = TelemetryAssembler(flying_altitude_m=p.flying_altitude_m)
        self._counters = MavlinkLinkCounters()
        self._clock = EventLoopClock()
        self._parts: Mailbox[JpegPart] = Mailbox.latest_value("frames")
        self._camera: MjpegReader | None = None
        self._stamps = StampClock(max_age_s=p.mjpeg.max_timestamp_age_s)
        self._camera_known = asyncio.Event()
        self._vehicle: _Vehicle | None = None
        self._vehicle_seen = asyncio.Event()
        self._systems_heard: set[int] = set()
        self._last_heartbeat_s = -math.inf
        self._connected = False
        self._peer: Any = None
        self._impostors: set[Any] = set()
        self._transport: asyncio.DatagramTransport | None = None
        self._tlog: TlogWriter | None = None
        self._tasks = LinkTasks("mavlink")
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
        await connect_or_close(self._vehicle_seen, self.params.connect_timeout_s,
                               close=self._close, silence_report=self._silence_report)
        self._tasks.spawn(self._configure_vehicle(), "configure")
        self._tasks.spawn(self._run_camera(), "camera")
        return self

    async def frames(self) -> AsyncIterator[CameraFrame]:
        async for part in self._parts.stream():
            assert self._camera is not None  # parts come only from the camera reader
            frame = self._camera.decode_part(part)
            if frame is not None:
                yield frame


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
        merged |= overwritten_counters(self._telemetry, self._parts, self._ranges)
        if self._camera is not None:
            merged |= self._camera.counters.as_dict()
        if self._tlog is not None:
            merged |= self._tlog.counters()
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
        ep = self.endpoint
        try:
            if ep.mode == "connect":
                self._peer = await resolve_ipv4(ep.host, ep.port)
                local = (local_host_for(self._peer[0]), 0)
            else:
                local = (ep.host, ep.port)
            self._transport = await open_udp(
                self._on_datagram, self._on_socket_error, local=local,
                receive_buffer_bytes=self.params.receive_buffer_bytes)
        except OSError as exc:
            raise LinkError(f"{SCHEME}: cannot open udp {ep.host}:{ep.port}: "
                            f"{exc.strerror or exc}") from None
        if self._tlog_path is not None:
            self._tlog = TlogWriter(self._tlog_path)
        self._tasks.spawn(self._heartbeats(), "heartbeat")
        self._tasks.spawn(self._watchdog(), "watchdog")

    async def _close(self) -> None:
        await self._tasks.stop()
        for mailbox in (self._telemetry, self._parts, self._ranges):
            mailbox.close()
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None
        if self._signing_key is not None:
            save_timestamp(self._signing_key, self._codec.signing_timestamp)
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
        if addr != self._peer and not self._moved(frame, addr):
            self._report_impostor(addr)
            return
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

    def _moved(self, frame: RxFrame, addr: Any) -> bool:
        """After a link loss, the vehicle's own heartbeat from a new address is taken."""
        vehicle = self._vehicle
        if (self._connected or vehicle is None or frame.compid != vehicle.compid
                or not is_vehicle_heartbeat(frame.message)):
            return False
        log.warning("MAVLink vehicle %d heard at %s after link loss (was %s): following it",
                    vehicle.sysid, addr, self._peer)
        self._peer = addr
        self._counters.vehicle_moved += 1
        return True

    def _report_impostor(self, addr: Any) -> None:
        self._counters.rx_other_address += 1
        if addr not in self._impostors and len(self._impostors) < MAX_REPORTED_ADDRESSES:
            self._impostors.add(addr)
            log.warning("MAVLink frames claiming vehicle %d from %s, not its address %s: "
                        "ignored (rx_other_address)",
                        self._vehicle.sysid if self._vehicle else 0, addr, self._peer)

    def _on_vehicle_heartbeat(self, now_s: float) -> None:
        self._last_heartbeat_s = now_s
        if not self._connected:
            if self._vehicle_seen.is_set():
                self._counters.link_restored += 1
                log.warning("MAVLink vehicle heard again: link restored")
                self._tasks.spawn(self._configure_vehicle(), "reconfigure")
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
