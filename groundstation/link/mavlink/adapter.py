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
- SET_MESSAGE_INTERVAL for the telemetry it reads, and interval -1 (stop) for each message
  the codec does not read that the autopilot sends, once heard (ArduPilot's and PX4's
  default streams: GLOBAL_POSITION_INT, DISTANCE_SENSOR, ... a fifth of the datagrams, each
  a wake-up, a CRC and a .tlog write for nothing), MAV_CMD_REQUEST_MESSAGE for the camera's
  VIDEO_STREAM_INFORMATION, whose URI feeds the MJPEG reader; OPTICAL_FLOW, read only
  without a fresh LOCAL_POSITION_NED, is slowed to the status rate while those come and
  asked for at the telemetry rate again once they stop (`POSITION_FRESH_S`);
- the control interface from the vehicle's HEARTBEAT and AUTOPILOT_VERSION (`mavlink.modes`):
  velocity setpoints in GUIDED (ArduPilot) / OFFBOARD (PX4), or MANUAL_CONTROL with the
  autopilot's own z convention; the mode switched to before take-off and checked in every
  HEARTBEAT, a mode change it did not ask for being a hand-over (no more commands);
- the tile fixes to the vehicle as VISION_POSITION_ESTIMATE (`send_position`);
- OBSTACLE_DISTANCE to range sweeps;
- a .tlog of every valid frame, both directions, when given a path.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import deque
from collections.abc import AsyncIterator, Awaitable, Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

from pymavlink.dialects.v20 import common as mavlink

from groundstation.control.plant import PlantParams
from groundstation.errors import (
    CommandDeniedError,
    ConfigError,
    InputError,
    LinkError,
    LinkTimeoutError,
)
from groundstation.link.counters import LinkCounters, overwritten_counters
from groundstation.link.datagram import local_host_for, open_udp, resolve_ipv4
from groundstation.link.mavlink.codec import (
    MavlinkCodec,
    RxFrame,
    command_name,
    is_vehicle_heartbeat,
    result_name,
)
from groundstation.link.mavlink.modes import (
    GENERIC,
    AutopilotProfile,
    Interface,
    Mode,
    ModeWatch,
    choose_interface,
    mode_name,
    offers_setpoints,
    profile_for,
)
from groundstation.link.mavlink.params import SCHEME, MavlinkEndpoint, MavlinkParams, parse_uri
from groundstation.link.mavlink.setpoints import (
    ModelShaper,
    VelocitySetpoint,
    velocity_setpoint,
    vision_pose,
)
from groundstation.link.mavlink.signing import first_timestamp, load_key, save_timestamp
from groundstation.link.mavlink.telemetry import TelemetryAssembler, range_reading
from groundstation.link.mjpeg import MjpegReader
from groundstation.link.stamp_clock import StampClock
from groundstation.link.streams import MailboxStreams
from groundstation.link.tasks import LinkTasks
from groundstation.link.tlog import TlogWriter
from groundstation.link.waiting import (
    EventLoopClock,
    connect_or_close,
    wait_for_flight_state,
    within,
)
from groundstation.mailbox import Mailbox
from groundstation.ports import Clock
from groundstation.types import HOVER, CameraFrame, Command, FlightState

log = logging.getLogger(__name__)

FORCE_DISARM = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in flight
STATUSTEXT_RECENT_S = 5.0  # a STATUSTEXT this recent explains a refusal
MAX_REPORTED_ADDRESSES = 64  # impostor addresses logged by name; later ones only counted
POSITION_FRESH_S = 1.0  # LOCAL_POSITION_NED older than this: velocities from OPTICAL_FLOW
STOP_STREAM_US = -1.0  # SET_MESSAGE_INTERVAL's interval that stops a message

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
    commands_withheld: int = 0  # motion commands not sent: not (or no longer) in control
    mode_changes: int = 0  # flight modes seen in the vehicle's heartbeat, after the first
    handovers: int = 0  # mode changes the ground station did not ask for
    vision_sent: int = 0  # VISION_POSITION_ESTIMATE
    vision_no_clock: int = 0  # fixes not sent: the vehicle's clock is not known yet
    preflight_retries: int = 0  # take-off mode or arming refused, tried again


@dataclass(frozen=True, slots=True)
class _Vehicle:
    sysid: int
    compid: int


class MavlinkUdpLink(MailboxStreams):
    """`DroneLink` over MAVLink/UDP. Use `async with MavlinkUdpLink.from_uri(uri) as link:`."""

    def __init__(self, endpoint: MavlinkEndpoint, params: MavlinkParams | None = None, *,
                 plant: PlantParams | None = None, tlog_path: str | Path | None = None,
                 clock: Clock | None = None) -> None:
        """`plant`: eq. (1), whose gains turn commands into velocity setpoints
        (`mavlink.setpoints`); the flight's own plant section, so the loops see one plant.
        `clock`: the flight's (a lockstep one included) for every period, deadline and
        receive stamp; the network's own waits (an ACK, a connect) stay on the event loop."""
        super().__init__()
        self.endpoint = endpoint
        self.params = params or MavlinkParams()
        self._plant = plant or PlantParams()
        self._shaper = ModelShaper(self._plant)
        self._tlog_path = tlog_path
        p = self.params
        self._signing_key = load_key(p.signing_key) if p.signing_key else None
        self._codec = MavlinkCodec(
            sysid=p.gcs_sysid, compid=p.gcs_compid,
            signing_key=self._signing_key.secret if self._signing_key is not None else None,
            signing_timestamp=(first_timestamp(self._signing_key, time.time())
                               if self._signing_key is not None else 0))
        self._assembler = TelemetryAssembler(flying_altitude_m=p.flying_altitude_m,
                                             position_fresh_s=POSITION_FRESH_S)
        self._rates_set = False  # the message rates of `_configure_vehicle` are asked for
        self._flow_standby = False  # OPTICAL_FLOW slowed: LOCAL_POSITION_NED comes
        self._stopped: set[int] = set()  # unread messages of the vehicle, asked to stop
        self._position_heard_s = -math.inf
        self._counters = MavlinkLinkCounters()
        self._clock: Clock = clock or EventLoopClock()
        self._frames: Mailbox[CameraFrame] = Mailbox.latest_value("frames")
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
        self._modes = ModeWatch(GENERIC)
        self._interface: Interface = "manual"
        self._in_control = False  # motion commands go out (modes known and entered)
        self._busy = False  # a take-off or landing of the link's own is under way
        self._streaming_zero = False  # zero setpoints from the link itself (PX4 OFFBOARD)
        self._version: Any = None
        self._version_seen = asyncio.Event()
        self._heartbeat_seen = asyncio.Event()  # replaced after each vehicle heartbeat
        self._opened_s = 0.0
        self._mode_name = "unknown"

    @classmethod
    def from_uri(cls, uri: str, params: MavlinkParams | None = None, *,
                 plant: PlantParams | None = None, tlog_path: str | Path | None = None,
                 clock: Clock | None = None) -> MavlinkUdpLink:
        endpoint, merged = parse_uri(uri, params)
        return cls(endpoint, merged, plant=plant, tlog_path=tlog_path, clock=clock)

    # ---- the DroneLink port -------------------------------------------------------------

    async def __aenter__(self) -> Self:
        await self._open()
        await connect_or_close(self._vehicle_seen, self.params.connect_timeout_s,
                               close=self._close, silence_report=self._silence_report)
        try:
            await self._choose_interface()
        except BaseException:
            await self._close()
            raise
        self._tasks.spawn(self._configure_vehicle(), "configure")
        self._tasks.spawn(self._run_camera(), "camera")
        return self

    def frames(self) -> AsyncIterator[CameraFrame]:
        """Each frame still a JPEG: its first reader decodes it (`mjpeg`), a broken one to
        None (counted `img_decode_fail`)."""
        return self._frames.stream()

    def send_command(self, cmd: Command) -> None:
        """One motion command on the chosen interface; withheld (counted) before the
        vehicle is in the ground station's mode and after a hand-over."""
        vehicle = self._vehicle
        if vehicle is None:
            self._counters.tx_no_peer += 1
            return
        if self._modes.handed_over or (self._modes.profile.has_modes and not self._in_control):
            self._counters.commands_withheld += 1
            return
        if self._interface == "setpoint":
            safe = self._codec.limit(cmd)
            self._send_setpoint(self._shaper.step(safe, self._clock.now_s())
                                if self.params.setpoint_shaping == "model"
                                else velocity_setpoint(safe, self._plant), vehicle)
        else:
            self._send(self._codec.manual_control(cmd, vehicle.sysid,
                                                  z_mode=self._modes.profile.z_mode))
        self._counters.commands_sent += 1

    def send_position(self, time_s: float, x_m: float, y_m: float, altitude_m: float,
                      yaw_rad: float, quality: float) -> None:
        """A room-frame position (a tile fix) to the vehicle's estimator as
        VISION_POSITION_ESTIMATE, stamped `usec` on the vehicle's boot clock (`VisionSink`)."""
        vehicle_s = self._stamps.to_vehicle(time_s)
        if self._vehicle is None or vehicle_s is None:
            self._counters.vision_no_clock += 1
            return
        position, attitude, variances = vision_pose(x_m, y_m, altitude_m, yaw_rad, quality,
                                                    self._assembler.tilt_rad, self.params.vision)
        self._send(self._codec.vision_position_estimate(round(vehicle_s * 1e6), position,
                                                        attitude, variances))
        self._counters.vision_sent += 1

    @property
    def interface(self) -> Interface:
        """The control interface chosen at connect (`mavlink.modes`)."""
        return self._interface

    @property
    def autopilot(self) -> AutopilotProfile:
        return self._modes.profile

    @property
    def handed_over(self) -> bool:
        """The vehicle left the ground station's mode unasked: no more motion commands."""
        return self._modes.handed_over

    async def takeoff(self, *, timeout: float) -> None:
        """Into the take-off mode (ArduPilot: GUIDED), arm, NAV_TAKEOFF, wait for FLYING,
        then into the mode of the interface (PX4: OFFBOARD, with setpoints streaming
        first); commands go out from then on."""
        deadline = self._deadline(timeout)
        self._refuse_after_handover("take-off")
        self._busy = True
        try:
            await self._take_off(deadline)
        finally:
            self._busy = self._streaming_zero = False
        self._shaper.reset()  # from rest: the autopilot holds after its take-off
        self._in_control = self._modes.profile.has_modes and not self._modes.handed_over

    async def _take_off(self, deadline: float) -> None:
        profile = self._modes.profile
        self._send_origin()
        takeoff_mode = profile.takeoff_mode
        if takeoff_mode is not None:
            await self._until_ready(lambda: self._set_mode(takeoff_mode, deadline), deadline)
        if not self._assembler.armed:
            await self._until_ready(lambda: self._arm_disarm(1.0, 0.0, deadline), deadline)
        streams = profile.stream_before_mode and self._interface == "setpoint"
        self._streaming_zero = streams
        await self._command(mavlink.MAV_CMD_NAV_TAKEOFF,
                            (0, 0, 0, self._yaw_deg(), 0, 0, self.params.takeoff_altitude_m),
                            deadline=deadline)
        await wait_for_flight_state(self._telemetry, FlightState.FLYING, action="take-off",
                                    clock=self._clock, deadline_s=deadline)
        mode = profile.mode_for(self._interface)
        if mode is not None and mode != profile.takeoff_mode:
            if streams:  # the stream began with the take-off: make sure it is long enough
                await self._clock.sleep_until(self._clock.now_s() + self.params.offboard_lead_s)
            await self._set_mode(mode, deadline)

    async def land(self, *, timeout: float) -> None:
        """The autopilot's LAND mode (NAV_LAND without modes); wait for LANDED."""
        deadline = self._deadline(timeout)
        self._refuse_after_handover("landing")
        land_mode = self._modes.profile.land_mode
        was_in_control, self._in_control = self._in_control, False
        self._busy = True
        try:
            if land_mode is None:
                await self._command(mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, self._yaw_deg(), 0, 0, 0),
                                    deadline=deadline)
            else:
                await self._set_mode(land_mode, deadline)
        except LinkError:
            self._in_control = was_in_control and not self._modes.handed_over
            raise
        finally:
            self._busy = False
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
        merged |= overwritten_counters(self._telemetry, self._frames, self._ranges)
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

        async def exchange() -> Any:
            async with lock:  # one of each command in flight: ACKs carry only the id
                acks: asyncio.Queue[Any] = asyncio.Queue()
                self._acks[command] = acks
                try:
                    return await self._send_until_answered(command, params, vehicle, acks)
                finally:
                    del self._acks[command]

        try:
            ack = await within(self._clock, deadline, exchange())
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

    # ---- modes and the control interface -------------------------------------------------

    async def _choose_interface(self) -> None:
        """Pick the interface (module note); a setting the vehicle contradicts is a
        `ConfigError` at connect."""
        p, profile = self.params, self._modes.profile
        if p.z_mode != "auto" and p.z_mode != profile.z_mode:
            raise ConfigError(f"z_mode={p.z_mode}: the {profile.name} autopilot reads "
                              f"MANUAL_CONTROL z as {profile.z_mode} (leave z_mode unset)")
        offered = None
        if profile.has_modes:
            await self._request_version()
            offered = None if self._version is None else offers_setpoints(self._version)
        try:
            self._interface = choose_interface(profile, p.interface, offered)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        log.info("MAVLink vehicle: %s autopilot, %s interface", profile.name, self._interface)
        self._send_origin()
        if profile.stream_before_mode and self._interface == "setpoint":
            self._tasks.spawn(self._zero_setpoints(), "zero-setpoints")

    def _send_origin(self) -> None:
        """SET_GPS_GLOBAL_ORIGIN for an autopilot whose EKF needs one (idempotent: the same
        origin each time, at connect and before each take-off)."""
        p, vehicle = self.params, self._vehicle
        if vehicle is None or not self._modes.profile.needs_origin:
            return
        self._send(self._codec.gps_global_origin(
            vehicle.sysid, round(p.origin_latitude_deg * 1e7), round(p.origin_longitude_deg * 1e7),
            round(p.origin_altitude_m * 1000)))

    async def _request_version(self) -> None:
        """AUTOPILOT_VERSION, asked with MAV_CMD_REQUEST_MESSAGE; None after
        `version_timeout_s` (the autopilot family then decides)."""
        timeout_s = self.params.version_timeout_s
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(timeout_s):
                try:
                    await self.command_long(mavlink.MAV_CMD_REQUEST_MESSAGE,
                                            (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                             0, 0, 0, 0, 0, 0), timeout=timeout_s)
                except LinkError as exc:
                    log.info("AUTOPILOT_VERSION not given: %s", exc)
                await self._version_seen.wait()
        if self._version is None:
            log.warning("no AUTOPILOT_VERSION within %g s: the %s defaults apply", timeout_s,
                        self._modes.profile.name)

    async def _set_mode(self, mode: Mode, deadline: float) -> None:
        """MAV_CMD_DO_SET_MODE, then the mode in a HEARTBEAT within `mode_confirm_s`."""
        before = self._modes.switching(mode)
        try:
            await self._command(mavlink.MAV_CMD_DO_SET_MODE, mode.set_mode_params,
                                deadline=deadline)
            confirm_by = min(deadline, self._clock.now_s() + self.params.mode_confirm_s)
            try:
                await within(self._clock, confirm_by, self._shown(mode))
            except TimeoutError:
                raise LinkTimeoutError(
                    f"mode {mode.name} accepted, but the heartbeat did not show it within "
                    f"{self.params.mode_confirm_s:g} s" + self._recent_statustext()) from None
        except BaseException:
            self._modes.restore(before)
            raise
        self._modes.settled(mode)

    async def _shown(self, mode: Mode) -> None:
        while not self._modes.shows(mode):
            self._refuse_after_handover(f"mode {mode.name}")
            await self._heartbeat_seen.wait()

    async def _until_ready(self, attempt: Callable[[], Awaitable[None]], deadline: float,
                           ) -> None:
        """Before take-off, a refusal may only mean that the vehicle's estimate has not
        converged on the vision fixes yet ("no position"): try again every
        `preflight_retry_s` until the deadline, then raise the last refusal."""
        while True:
            try:
                await attempt()
                return
            except CommandDeniedError:
                retry_s = self._clock.now_s() + self.params.preflight_retry_s
                if retry_s >= deadline or self._modes.handed_over:
                    raise
                self._counters.preflight_retries += 1
                await self._clock.sleep_until(retry_s)

    def _refuse_after_handover(self, action: str) -> None:
        if self._modes.handed_over:
            raise CommandDeniedError(f"{action}: the vehicle was taken over (mode "
                                     f"{self._mode_name}); start a new flight to fly it again")

    def _on_mode(self, heartbeat: Any) -> None:
        """Each vehicle heartbeat: its mode, and the hand-over rule (`ModeWatch`)."""
        previous = self._modes.current
        taken_over = self._modes.observe(int(heartbeat.custom_mode), self._assembler.armed)
        self._mode_name = mode_name(heartbeat)
        if previous is not None and self._modes.current != previous:
            self._counters.mode_changes += 1
            if self._modes.profile.has_modes:  # a generic vehicle's custom_mode is its own
                log.info("vehicle mode: %s", self._mode_name)
        if not taken_over and self._found_in_mode():
            mode = self._modes.profile.mode_for(self._interface)
            assert mode is not None
            self._modes.settled(mode)
            self._shaper.reset()
            self._in_control = True
            log.warning("the vehicle flies in %s already (put there by its operator): the "
                        "ground station flies it", self._mode_name)
        if taken_over:
            self._in_control = False
            self._assembler.handed_over = True
            self._counters.handovers += 1
            log.warning("the vehicle changed to mode %s unasked: handed over, no more "
                        "commands from the ground station", self._mode_name)
        seen, self._heartbeat_seen = self._heartbeat_seen, asyncio.Event()
        seen.set()

    def _found_in_mode(self) -> bool:
        """A vehicle found flying in the interface's mode before this link took it off (a
        new flight after a hand-over, its operator having switched it back): flown from
        there. Never during the link's own take-off or landing, never after a hand-over."""
        mode = self._modes.profile.mode_for(self._interface)
        return (mode is not None and self._interface == "setpoint" and not self._in_control
                and not self._busy and not self._modes.handed_over and self._assembler.armed
                and self._assembler.landed_state is FlightState.FLYING and self._modes.shows(mode))

    async def _zero_setpoints(self) -> None:
        """Zero-velocity setpoints while `_streaming_zero` (PX4 enters OFFBOARD only with
        setpoints already streaming)."""
        period_s = 1.0 / self.params.setpoint_stream_hz
        next_s = self._clock.now_s()
        while True:
            vehicle = self._vehicle
            if self._streaming_zero and vehicle is not None and not self._modes.handed_over:
                self._send_setpoint(velocity_setpoint(HOVER, self._plant), vehicle)
            next_s += period_s
            await self._clock.sleep_until(next_s)

    def _send_setpoint(self, setpoint: VelocitySetpoint, vehicle: _Vehicle) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, in the body frame or turned into local NED."""
        yaw = self._assembler.yaw_ned_rad
        if self.params.setpoint_frame == "local" and yaw is not None:
            frame, velocity = mavlink.MAV_FRAME_LOCAL_NED, setpoint.in_local_ned(yaw)
        else:
            frame = self._modes.profile.body_frame
            velocity = (setpoint.forward_mps, setpoint.right_mps, setpoint.down_mps)
        boot_ms = round((self._clock.now_s() - self._opened_s) * 1000) & 0xFFFFFFFF
        self._send(self._codec.velocity_setpoint(
            vehicle.sysid, vehicle.compid, frame=frame, velocity_mps=velocity,
            yaw_rate_cw_rad_s=setpoint.yaw_rate_cw_rad_s, time_boot_ms=boot_ms))

    def _yaw_deg(self) -> float:
        yaw = self._assembler.yaw_ned_rad
        return 0.0 if yaw is None else math.degrees(yaw)

    def _recent_statustext(self) -> str:
        now = time.monotonic()
        recent = [text for t, text in self._statustext if now - t <= STATUSTEXT_RECENT_S]
        return f" (vehicle said: {recent[-1]!r})" if recent else ""

    # ---- background work ----------------------------------------------------------------

    async def _heartbeats(self) -> None:
        next_s = self._clock.now_s()
        while True:
            self._send(self._codec.heartbeat())
            self._counters.heartbeats_sent += 1
            next_s += self.params.heartbeat_period_s
            await self._clock.sleep_until(next_s)

    async def _watchdog(self) -> None:
        period_s = min(0.1, self.params.link_loss_s / 4)  # also the .tlog flush period
        while True:
            await self._clock.sleep_until(self._clock.now_s() + period_s)
            silent_s = self._clock.now_s() - self._last_heartbeat_s
            if self._connected and silent_s > self.params.link_loss_s:
                self._connected = False
                self._counters.link_lost += 1
                log.warning("MAVLink vehicle %d silent for %.1f s: link lost",
                            self._vehicle.sysid if self._vehicle else 0, silent_s)
            stale_s = self._clock.now_s() - self._position_heard_s
            if self._flow_standby and stale_s > POSITION_FRESH_S:
                self._set_flow_rate(standby=False)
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
        self._rates_set = self._flow_standby = False
        self._stopped.clear()  # (a vehicle that rebooted streams its defaults again)
        for msg_id, rate_hz in rates:
            await self._set_rate(msg_id, rate_hz)
        self._rates_set = True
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

    async def _set_rate(self, msg_id: int, rate_hz: float) -> None:
        await self._set_interval(msg_id, 1e6 / rate_hz)

    async def _set_interval(self, msg_id: int, interval_us: float) -> None:
        p = self.params
        budget_s = p.command_attempts * p.command_ack_timeout_s + p.command_in_progress_s
        try:
            await self.command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                    (msg_id, interval_us, 0, 0, 0, 0, 0), timeout=budget_s)
        except CommandDeniedError as exc:  # a vehicle without that message says so
            self._counters.rate_requests_failed += 1
            log.info("message rate for id %d not set: %s", msg_id, exc)
        except LinkTimeoutError as exc:
            self._counters.rate_requests_failed += 1
            log.warning("message rate for id %d not set: %s", msg_id, exc)

    def _set_flow_rate(self, *, standby: bool) -> None:
        """OPTICAL_FLOW at the status rate while LOCAL_POSITION_NED gives the velocities
        (the assembler reads flow only without it: 30 Hz of frames parsed for nothing), at
        the telemetry rate once it stopped; the standby keeps a vehicle that loses its
        position estimate from flying blind until the full rate is back."""
        self._flow_standby = standby
        p = self.params
        self._tasks.spawn(self._set_rate(mavlink.MAVLINK_MSG_ID_OPTICAL_FLOW,
                                         p.status_rate_hz if standby else p.telemetry_rate_hz),
                          "flow rate")

    def _stop_unread(self, sysid: int, compid: int, msg_id: int) -> None:
        """A message of the vehicle's autopilot that nothing here reads: asked to stop once
        the rates asked for are set (one command at a time before), and once (a vehicle
        that refuses goes on sending it, dropped by the codec unparsed)."""
        vehicle = self._vehicle
        if (self._rates_set and vehicle is not None and (sysid, compid) == (vehicle.sysid,
                                                                            vehicle.compid)
                and msg_id not in self._stopped):
            self._stopped.add(msg_id)
            self._tasks.spawn(self._set_interval(msg_id, STOP_STREAM_US), "stop a stream")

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
            self._camera = MjpegReader(uri, self._frames.put, self.params.mjpeg, self._stamps,
                                       now=self._clock.now_s)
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
        self._opened_s = self._clock.now_s()
        self._tasks.spawn(self._heartbeats(), "heartbeat")
        self._tasks.spawn(self._watchdog(), "watchdog")

    async def _close(self) -> None:
        await self._tasks.stop()
        for mailbox in (self._telemetry, self._frames, self._ranges):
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
        now_s = self._clock.now_s()
        on_unread = self._stop_unread if addr == self._peer else None
        for frame in self._codec.decode_datagram(data, log_frame, on_unread):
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
            self._modes = ModeWatch(profile_for(message))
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
        elif kind == "AUTOPILOT_VERSION":
            self._version = message
            self._version_seen.set()
        elif kind == "STATUSTEXT":
            self._statustext.append((time.monotonic(), str(message.text)))
            log.info("vehicle: %s", message.text)
        elif kind == "OBSTACLE_DISTANCE":
            # A companion computer's sensor stamps on its own clock: its sweeps, on arrival.
            time_s = (self._measured_s(message.time_usec / 1e6, now_s)
                      if frame.compid == vehicle.compid else now_s)
            sweep = range_reading(message, time_s=time_s,
                                  yaw_ned_rad=self._assembler.yaw_ned_rad)
            if sweep is not None:
                self._counters.range_sweeps += 1
                self._ranges.put(sweep)
        elif frame.compid != vehicle.compid:
            self._counters.rx_other_component += 1  # e.g. a camera's own heartbeat
        else:
            if kind == "ATTITUDE":  # the vehicle's clock, for camera stamps
                self._stamps.observe(message.time_boot_ms / 1000.0, now_s)
            sample = self._assembler.update(message, self._measured_at(message, now_s))
            if kind == "LOCAL_POSITION_NED":
                self._position_heard_s = now_s
                if self._rates_set and not self._flow_standby:
                    self._set_flow_rate(standby=True)
            if kind == "HEARTBEAT":  # after the assembler: the armed flag is this beat's
                self._on_vehicle_heartbeat(now_s)
                self._on_mode(message)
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

    def _measured_s(self, stamp_s: float, now_s: float) -> float:
        """When the vehicle measured what a message stamped `stamp_s` on its clock carries,
        on our clock; its arrival (`now_s`) when the stamp cannot be mapped. A loaded ground
        station reads datagrams late and in bursts: a sweep placed with the pose of when it
        was read, while the drone turns at 3 rad/s, lands a static face where it was not,
        and the face seems to move."""
        local_s = self._stamps.to_local(stamp_s, now_s, time.time()) if stamp_s > 0 else None
        return now_s if local_s is None else local_s

    def _measured_at(self, message: Any, now_s: float) -> float:
        """`_measured_s` of a telemetry message, by the stamp its type carries."""
        if hasattr(message, "time_boot_ms"):
            return self._measured_s(message.time_boot_ms / 1000.0, now_s)
        if hasattr(message, "time_usec"):
            return self._measured_s(message.time_usec / 1e6, now_s)
        return now_s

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
