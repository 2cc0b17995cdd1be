"""The simulated drone as a MAVLink 2 vehicle: telemetry streams out, sticks and commands in.

The firmware's rules without a socket: datagrams come in through `receive_datagram`, frames
go out through the caller's `send(datagram, address)`: the UDP endpoint
(`sim_bridge.mavlink.endpoint`), or a list in memory for in-process lockstep use.
pymavlink's dialect `pymavlink.dialects.v20.common` is the encoder.

Datagrams are decoded by the ground station's codec (`groundstation.link.mavlink.codec`)
with the vehicle's settings: only `HANDLED` messages are read, signed frames are read
unverified, and a datagram is taken whole or not at all, so its counters (the ground
station's names) add up per datagram: `rx_datagrams == accepted + rejections`. A command
addressed to another system or component is the vehicle's own rule: not executed, counted
`rx_wrong_target` (a frame the codec accepted).

Who it is: the personality (`sim_bridge.mavlink.personality`): `ardupilot` (the default),
`px4` or `generic`, from `[sim.mavlink] autopilot` or the caller. It answers for the
HEARTBEAT's autopilot and modes, the sticks, mode changes, take-off, setpoints and vision
fixes; the rest (streams, message intervals, disarm, unknown commands) is the vehicle's.

Who is obeyed, like ArduPilot's SYSID_MYGCS: the generic vehicle takes every message only
from the configured ground-station system id (`[sim.mavlink] gcs_system_id`, 255 by
default); ArduPilot and PX4 gate only MANUAL_CONTROL and the GCS heartbeat of the failsafe
so (ArduPilot: the SYSID_MYGCS parameter), and take commands, setpoints and fixes from any
system, as the real ones do. What is ignored so is counted `rx_not_my_gcs`. With a signing
key (`signing_key`), the codec reads only frames signed with it and every frame sent is
signed.

Addressing, like SITL: telemetry goes to the configured ground-station address and to every
peer that sent a valid MAVLink frame in the last `peer_timeout_s`.

Frames at the edge (the core speaks the project's frames, see ground-pattern.md):
- MANUAL_CONTROL of the generic vehicle -> Command (ArduPilot and PX4: their RC
  convention, see `personality.py`) (each axis / 1000; INT16_MAX = axis unused = 0; any
  other value beyond +-1000 is the codec's `rx_out_of_range`):
  x -> forward (+ = forward), y -> left = -y (MAVLink + = right), z -> up (vertical speed;
  0 holds the altitude, -1000..1000, not a 0..1000 throttle), r -> yaw_ccw = -r (MAVLink
  + = clockwise, as PX4 and ArduPilot read it).
- Room -> NED: room +x is north, room +y is west, up is -down. So ATTITUDE yaw =
  -room yaw (clockwise from north), yawspeed = -room yaw rate; roll and pitch are the same
  numbers in both (roll + = right side down, pitch + = nose up).
- OPTICAL_FLOW: flow_comp_m_x = body forward ground velocity, flow_comp_m_y = body RIGHT
  ground velocity (= -left), in m/s (FRD body axes); ground_distance = height above the
  floor in m; quality 255 airborne, 0 on the floor; flow_x/flow_y/flow_rate_* unused (0).
- OBSTACLE_DISTANCE: MAV_FRAME_BODY_FRD, element 0 is the leftmost sector, angle_offset its
  centre in degrees (negative = left of forward), increment_f the sector width clockwise;
  distances in cm, max_distance + 1 = nothing seen, UINT16_MAX = element unused.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import (
    AXIS_UNUSED,
    MavlinkCodec,
    enable_signing,
)
from sim_bridge.drone import CommandOutcome, CommandVerdict, SimDrone, VehiclePhase
from sim_bridge.mavlink import measurements, telemetry_messages
from sim_bridge.mavlink.external_nav import VehicleEstimate
from sim_bridge.mavlink.param_protocol import ENCODING, ParameterServer
from sim_bridge.mavlink.param_protocol import HANDLED as PARAM_MESSAGES
from sim_bridge.mavlink.parameters import ParameterTable
from sim_bridge.mavlink.personality import VERDICT_RESULT, make_personality
from sim_bridge.protocols import Address, VideoStream
from sim_bridge.runner import TIME_EPS_S

HANDLED = frozenset({"HEARTBEAT", "MANUAL_CONTROL", "COMMAND_LONG", "SET_MODE",
                     "SET_POSITION_TARGET_LOCAL_NED", "VISION_POSITION_ESTIMATE",
                     "SET_GPS_GLOBAL_ORIGIN", "ODOMETRY", "RC_CHANNELS_OVERRIDE",
                     "PING"}) | PARAM_MESSAGES
"""The messages the vehicle reads: the codec counts any other as `rx_not_whitelisted`."""
FORCE_DISARM_MAGIC = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: disarm even in the air

LANDED_STATE = {
    VehiclePhase.LANDED: mavlink.MAV_LANDED_STATE_ON_GROUND,
    VehiclePhase.TAKING_OFF: mavlink.MAV_LANDED_STATE_TAKEOFF,
    VehiclePhase.FLYING: mavlink.MAV_LANDED_STATE_IN_AIR,
    VehiclePhase.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
}


@dataclass
class _Stream:
    """A periodic message: due at anchor + n * interval (no drift from adding up periods).
    Set `interval_s`, then `restart`: the due time is kept, not recomputed at every query
    (the runner asks for it several times per wake-up)."""

    interval_s: float | None  # None: not sent
    default_s: float | None
    anchor_s: float = 0.0
    n: int = 0
    next_due_s: float = field(init=False)

    def __post_init__(self) -> None:
        self._slot(self.anchor_s, self.n)

    def _slot(self, anchor_s: float, n: int) -> None:
        self.anchor_s, self.n = anchor_s, n
        self.next_due_s = math.inf if self.interval_s is None else anchor_s + n * self.interval_s

    def restart(self, t_s: float) -> None:
        self._slot(t_s, 0)

    def sent(self, t_s: float) -> None:
        """Move to the next slot; after a stall, resynchronise instead of bursting."""
        self._slot(self.anchor_s, self.n + 1)
        if self.next_due_s <= t_s + TIME_EPS_S:
            self._slot(t_s, 1)


def _interval(rate_hz: float) -> float | None:
    return 1.0 / rate_hz if rate_hz > 0 else None


class _Encoder:
    """pymavlink's MAVLink object as an encoder: `send()` numbers frames and hands them over."""

    def __init__(self, system_id: int, component_id: int, out: Callable[[bytes], None]) -> None:
        self._out = out
        self.mav = mavlink.MAVLink(self, srcSystem=system_id, srcComponent=component_id)

    def write(self, frame: bytes) -> None:  # called by MAVLink.send
        self._out(bytes(frame))


class MavlinkVehicle:
    """One vehicle on the wire around one `SimDrone`."""

    def __init__(
        self,
        sim: SimDrone,
        *,
        send: Callable[[bytes, Address], None],
        now: Callable[[], float],
        gcs: Address | None,
        video: VideoStream | None = None,
        signing_key: bytes | None = None,
        signing_timestamp: int = 0,
        autopilot: str | None = None,
        parameters: ParameterTable | None = None,
    ) -> None:
        """`now()` brings the world up to the present and returns it (the runner's `sync`);
        `signing_key`: sign and verify with it, from `signing_timestamp` on; `autopilot`: the
        personality (None: `[sim.mavlink] autopilot`); `parameters`: its table (None: a fresh
        one booted with `[sim.mavlink] params_preset`)."""
        self.sim = sim
        self._send = send
        self._now = now
        self.gcs = gcs
        self._video = video
        self._peers: dict[Address, float] = {}
        cfg = sim.config
        self.system_id, self.component_id = cfg.system_id, cfg.component_id
        self._codec = MavlinkCodec(sysid=self.system_id, compid=self.component_id,
                                   whitelist=HANDLED, accept_signed=True, accounting="datagram",
                                   signing_key=signing_key,
                                   signing_timestamp=signing_timestamp)
        self.counters = self._codec.counters  # tx_frames: every frame sent, to each peer
        self.rx_wrong_target = 0
        self.rx_not_my_gcs = 0
        self._signed = signing_key is not None
        self.tx_errors = 0
        self._encoder = _Encoder(self.system_id, self.component_id, self._broadcast)
        if signing_key is not None:
            enable_signing(self._encoder.mav, signing_key, signing_timestamp)
        self.autopilot = autopilot or cfg.mavlink.autopilot
        self.parameters = parameters or ParameterTable.for_autopilot(
            self.autopilot, preset=cfg.mavlink.params_preset)
        self.personality = make_personality(self.autopilot, sim, self.parameters,
                                            self.statustext)
        rates = cfg.mavlink
        defaults: dict[int, float | None] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: _interval(rates.heartbeat_rate_hz),
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: _interval(rates.sys_status_rate_hz),
            mavlink.MAVLINK_MSG_ID_ATTITUDE: _interval(rates.attitude_rate_hz),
            mavlink.MAVLINK_MSG_ID_OPTICAL_FLOW: _interval(rates.optical_flow_rate_hz),
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _interval(rates.extended_sys_state_rate_hz),
        }
        if sim.range_sensor is not None:
            defaults[mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE] = _interval(
                rates.obstacle_distance_rate_hz
            )
        if video is not None:
            defaults[mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION] = _interval(
                rates.video_stream_information_rate_hz
            )
        self._builders: dict[int, Callable[[float], mavlink.MAVLink_message]] = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self._heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self._sys_status,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self._attitude,
            mavlink.MAVLINK_MSG_ID_OPTICAL_FLOW: self._optical_flow,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self._extended_sys_state,
            mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE: self._obstacle_distance,
            mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION: self._video_stream_information,
        }
        telemetry = telemetry_messages.TelemetryMessages(self, self._encoder.mav, HANDLED)
        self._builders.update(telemetry.builders())  # AUTOPILOT_VERSION: on request only
        defaults.update({msg_id: _interval(rate_hz or 0.0)
                         for msg_id, rate_hz in telemetry.default_rates_hz().items()})
        self._params = ParameterServer(self.parameters, self._encoder.mav, self._emit,
                                       encoding=ENCODING[self.autopilot], say=self.statustext)
        t = sim.time_s
        self._streams = {
            msg_id: _Stream(interval, interval, anchor_s=t) for msg_id, interval in defaults.items()
        }
        self._streams_changed()

    # ----- scheduled output (the runner calls these) -----------------------------------------

    def next_due_s(self) -> float:
        return min(self._params.next_due_s(), self._streams_due_s)

    def _streams_changed(self) -> None:
        self._streams_due_s = min((s.next_due_s for s in self._streams.values()), default=math.inf)

    def pump(self, t_s: float) -> None:
        """Send every stream message due at or before t_s."""
        self._expire_peers(t_s)
        for msg_id, stream in self._streams.items():
            if stream.next_due_s <= t_s + TIME_EPS_S:
                self._emit_each(self._builders[msg_id](t_s))
                stream.sent(t_s)
        self._streams_changed()
        self._params.pump(t_s)  # the parameter list, paced

    # ----- input -----------------------------------------------------------------------------

    def receive_datagram(self, data: bytes, addr: Address) -> None:
        """Handle one datagram from `addr`; never raises for bad data (it is counted)."""
        valid: list[bytes] = []
        frames = self._codec.decode_datagram(data, valid.append)
        # A sender becomes a peer by any valid frame, read or not; when signing, only by a
        # frame signed with the key (an unsigned stranger gets no telemetry).
        if not (frames if self._signed else valid):
            return
        now = self._now()
        self._peers[addr] = now
        personality = self.personality
        for frame in frames:
            message = frame.message
            kind = message.get_type()
            if frame.sysid != self.gcs_system_id and personality.gated(kind):
                self.rx_not_my_gcs += 1  # a stranger: heard (a peer), never obeyed
            elif kind == "HEARTBEAT":
                if message.type == mavlink.MAV_TYPE_GCS:
                    personality.gcs_heartbeat(now)
            elif kind == "MANUAL_CONTROL":
                self._manual_control(message, now)
            elif kind == "COMMAND_LONG":
                self._command_long(message, now)
            elif kind == "SET_MODE":
                self._set_mode(message, now)
            elif kind == "SET_POSITION_TARGET_LOCAL_NED":
                if self._for_us(message.target_system, message.target_component):
                    personality.setpoint(message, now)
            elif kind == "VISION_POSITION_ESTIMATE":
                personality.vision(message, now)
            elif kind == "ODOMETRY":
                personality.odometry(message, now)
            elif kind == "RC_CHANNELS_OVERRIDE":
                if self._for_us(message.target_system, message.target_component):
                    personality.rc_override([message.chan1_raw, message.chan2_raw,
                                             message.chan3_raw, message.chan4_raw], now)
            elif kind in PARAM_MESSAGES:
                if self._for_us(message.target_system, message.target_component):
                    self._params.handle(message, now)
            elif kind == "PING":
                if message.target_system == 0:  # a request (a reply would name us)
                    self._emit(telemetry_messages.ping_reply(self._encoder.mav, message))
            else:  # SET_GPS_GLOBAL_ORIGIN, the last of `HANDLED`
                self._set_origin(message)

    @property
    def signing_timestamp(self) -> int:
        """The next outgoing signing timestamp (persist it when the vehicle stops)."""
        return int(self._encoder.mav.signing.timestamp)

    def _for_us(self, system: int, component: int | None = None) -> bool:
        """Addressed to this vehicle (0: to every one); if not, counted `rx_wrong_target`."""
        if system in (0, self.system_id) and component in (None, 0, self.component_id):
            return True
        self.rx_wrong_target += 1
        return False

    @property
    def gcs_system_id(self) -> int:
        """The only system whose sticks and failsafe heartbeat count (SYSID_MYGCS)."""
        if "SYSID_MYGCS" in self.parameters:
            return int(self.parameters.get("SYSID_MYGCS"))
        return self.sim.config.mavlink.gcs_system_id

    def _manual_control(self, m: Any, now: float) -> None:
        if not self._for_us(m.target):
            return
        x, y, z, r = (None if v == AXIS_UNUSED else int(v) for v in (m.x, m.y, m.z, m.r))
        self.personality.manual_control(x, y, z, r, now)

    def _set_mode(self, m: Any, now: float) -> None:
        """SET_MODE answered as ArduPilot does (COMMAND_ACK of command 11) or PX4 (it runs it
        as DO_SET_MODE, 176); the generic vehicle has no modes and does not answer."""
        if not self._for_us(m.target_system):
            return
        result = self.personality.set_mode(int(m.base_mode), int(m.custom_mode), now)
        if result is None:
            return
        command = (mavlink.MAV_CMD_DO_SET_MODE if self.autopilot == "px4"
                   else mavlink.MAVLINK_MSG_ID_SET_MODE)
        src = m.get_header()
        self._emit(self._encoder.mav.command_ack_encode(
            command, result, target_system=src.srcSystem, target_component=src.srcComponent))

    def _set_origin(self, m: Any) -> None:
        """SET_GPS_GLOBAL_ORIGIN: the EKF origin (the first one counts); answered with the
        origin in use as GPS_GLOBAL_ORIGIN, as ArduPilot does."""
        if not self._for_us(m.target_system) or self.personality.mode is None:
            return
        self.personality.set_origin(int(m.latitude), int(m.longitude), int(m.altitude))
        origin = self.personality.estimate.origin
        assert origin is not None
        self._emit(self._encoder.mav.gps_global_origin_encode(
            *origin, round(self.sim.time_s * 1e6)))

    def _command_long(self, m: Any, now: float) -> None:
        if not self._for_us(m.target_system, m.target_component):
            return
        cmd = int(m.command)
        followup: mavlink.MAVLink_message | None = None
        params = [float(m.param1), m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
        result = self.personality.command(cmd, params, now)
        if result is not None:
            self._ack(m, result)
            return
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            outcome = self._arm_disarm(m.param1, m.param2)
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            height = m.param7 if math.isfinite(m.param7) and m.param7 > 0 else None
            outcome = self.sim.takeoff(height)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            outcome = self.sim.land()
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            outcome = self._set_message_interval(m.param1, m.param2, now)
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            outcome, followup = self._get_message_interval(m.param1)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            outcome, followup = self._request_message(m.param1, now)
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            outcome, followup = self._request_message(mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, now)
        elif cmd == mavlink.MAV_CMD_GET_HOME_POSITION:
            outcome, followup = self._request_message(mavlink.MAVLINK_MSG_ID_HOME_POSITION, now)
            if not followup:  # the legacy request fails without a home, as on ArduPilot
                self._ack(m, mavlink.MAV_RESULT_FAILED)
                return
        else:
            self._ack(m, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        self._ack(m, VERDICT_RESULT[outcome.verdict])
        if followup is not None:
            self._emit_each(followup)

    def _arm_disarm(self, param1: float, param2: float) -> CommandOutcome:
        if param1 == 1.0:
            return self.sim.arm()
        if param1 == 0.0:
            return self.sim.disarm(force=param2 == FORCE_DISARM_MAGIC)
        return CommandOutcome(CommandVerdict.DENIED, f"param1 must be 0 or 1, got {param1}")

    def _stream_id(self, value: float) -> int | None:
        if not math.isfinite(value) or value != int(value) or int(value) not in self._streams:
            return None
        return int(value)

    def _set_message_interval(self, msg: float, interval_us: float, now: float) -> CommandOutcome:
        msg_id = self._stream_id(msg)
        if msg_id is None:
            return CommandOutcome(
                CommandVerdict.DENIED, f"message {msg} is not streamed by this vehicle")
        stream = self._streams[msg_id]
        if interval_us == 0:
            stream.interval_s = stream.default_s
        elif interval_us == -1:
            stream.interval_s = None
        elif math.isfinite(interval_us) and interval_us > 0:
            # No faster than the physics: a message per physics step at most.
            stream.interval_s = max(interval_us * 1e-6, self.sim.dt_s)
        else:
            return CommandOutcome(CommandVerdict.DENIED, f"interval {interval_us} us")
        stream.restart(now)
        self._streams_changed()
        return CommandOutcome(CommandVerdict.ACCEPTED, "")

    def _get_message_interval(
        self, msg: float
    ) -> tuple[CommandOutcome, mavlink.MAVLink_message | None]:
        msg_id = self._stream_id(msg)
        if msg_id is None:
            return CommandOutcome(CommandVerdict.DENIED, "not streamed"), None
        interval = self._streams[msg_id].interval_s
        us = -1 if interval is None else round(interval * 1e6)
        reply = self._encoder.mav.message_interval_encode(msg_id, us)
        return CommandOutcome(CommandVerdict.ACCEPTED, ""), reply

    def _request_message(
        self, msg: float, now: float
    ) -> tuple[CommandOutcome, mavlink.MAVLink_message | None]:
        """Any message the vehicle builds; ACCEPTED even if it has nothing to say (no home yet),
        as ArduPilot answers."""
        if not math.isfinite(msg) or msg != int(msg) or int(msg) not in self._builders:
            return CommandOutcome(CommandVerdict.DENIED, "not available"), None
        return CommandOutcome(CommandVerdict.ACCEPTED, ""), self._builders[int(msg)](now)

    def _ack(self, m: Any, result: int) -> None:
        src = m.get_header()
        self._emit(
            self._encoder.mav.command_ack_encode(
                m.command, result, target_system=src.srcSystem, target_component=src.srcComponent
            )
        )

    # ----- output ----------------------------------------------------------------------------

    def _emit(self, message: mavlink.MAVLink_message) -> None:
        self._encoder.mav.send(message)

    def _emit_each(self, built: mavlink.MAVLink_message | list[mavlink.MAVLink_message]) -> None:
        """What a builder made: one message, or a list (none: nothing to say now)."""
        for message in built if isinstance(built, list) else [built]:
            self._emit(message)

    def _broadcast(self, frame: bytes) -> None:
        targets = set(self._peers)
        if self.gcs is not None:
            targets.add(self.gcs)
        for addr in targets:
            try:
                self._send(frame, addr)
                self.counters.tx_frames += 1
            except OSError:
                self.tx_errors += 1

    def _expire_peers(self, t_s: float) -> None:
        timeout = self.sim.config.mavlink.peer_timeout_s
        for addr in [a for a, seen in self._peers.items() if t_s - seen > timeout]:
            del self._peers[addr]

    # ----- what the builders read (the personality's view) -----------------------------------

    @property
    def autopilot_id(self) -> int:
        return self.personality.autopilot_id

    @property
    def mode_name(self) -> str:
        mode = self.personality.mode
        return self.sim.phase.value if mode is None else mode.name

    @property
    def custom_mode(self) -> int:
        return self.personality.custom_mode()

    @property
    def base_mode(self) -> int:
        return self.personality.base_mode()

    @property
    def estimate(self) -> VehicleEstimate:
        return self.personality.estimate

    @property
    def home_ned_m(self) -> tuple[float, float, float] | None:
        return self.personality.home_ned_m

    def prearm_failures(self) -> list[str]:
        return self.personality.prearm_failures()

    def statustext(self, severity: int, text: str) -> None:
        """Send a STATUSTEXT now (MAVLink caps it at 50 characters)."""
        self._emit(self._encoder.mav.statustext_encode(severity, text.encode("ascii")[:50]))

    def _heartbeat(self, t_s: float) -> mavlink.MAVLink_message:
        return measurements.heartbeat(self._encoder.mav, self.personality)

    def _sys_status(self, t_s: float) -> mavlink.MAVLink_message:
        battery = self.sim.battery
        return self._encoder.mav.sys_status_encode(
            *telemetry_messages.sensor_bits(self),
            0,
            round(battery.voltage_v * 1000),
            -1,
            round(battery.remaining_pct),
            0,
            self.counters.rejected() % 65536,
            0,
            0,
            0,
            0,
        )

    def _attitude(self, t_s: float) -> mavlink.MAVLink_message:
        return measurements.attitude(self._encoder.mav, t_s, self.sim.measure_attitude())

    def _optical_flow(self, t_s: float) -> mavlink.MAVLink_message:
        return measurements.optical_flow(self._encoder.mav, t_s, self.sim.measure_flow())

    def _extended_sys_state(self, t_s: float) -> mavlink.MAVLink_message:
        return self._encoder.mav.extended_sys_state_encode(
            mavlink.MAV_VTOL_STATE_UNDEFINED, LANDED_STATE[self.sim.phase]
        )

    def _obstacle_distance(self, t_s: float) -> mavlink.MAVLink_message:
        scan = self.sim.scan_range()
        assert scan is not None  # only streamed when the drone has a range sensor
        return measurements.obstacle_distance(self._encoder.mav, t_s, scan)

    def _video_stream_information(self, t_s: float) -> mavlink.MAVLink_message:
        v = self._video
        assert v is not None  # only streamed when a camera server runs
        return self._encoder.mav.video_stream_information_encode(
            1,
            1,
            mavlink.VIDEO_STREAM_TYPE_TCP_MPEG,  # no MJPEG type exists; the uri says http
            mavlink.VIDEO_STREAM_STATUS_FLAGS_RUNNING,
            v.framerate_hz,
            v.width_px,
            v.height_px,
            0,
            0,
            round(v.hfov_deg),
            b"bottom camera",
            v.uri.encode("ascii"),
            mavlink.VIDEO_STREAM_ENCODING_UNKNOWN,
            1,  # a non-MAVLink camera attached to this autopilot
        )

    def counters_dict(self) -> dict[str, int]:
        return {**self.counters.as_dict(), "rx_wrong_target": self.rx_wrong_target,
                "rx_not_my_gcs": self.rx_not_my_gcs, "tx_errors": self.tx_errors}
