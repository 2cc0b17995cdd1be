"""MAVLink codec: datagram bytes ⇄ project values. Pure: no sockets, no clock reads.

pymavlink's generated dialect (`pymavlink.dialects.v20.common`) is the encoder and the payload
decoder; the framing in front of it is done here so that every way a datagram can be wrong
lands in exactly one named counter. Both sides of the link decode with it (the ground station
and the emulator's vehicle, `sim_bridge.mavlink.firmware`), each with its settings:

- `whitelist`: the messages the side reads (`WHITELIST` for the ground station); every other
  valid one is counted `rx_not_whitelisted`, never decoded, and named to `decode_datagram`'s
  `on_unread` (the ground station asks the vehicle to stop sending it);
- `accept_signed`: without a key, a signed frame is read unverified (as pymavlink does
  without a key) or, by default, rejected as `rx_bad_sig`;
- `signing_key` (32 bytes, from `mavlink.signing`): with it, every frame packed is signed
  and only frames signed with it are read: an unsigned one (MAVLink 1 included) is
  `rx_unsigned`, a wrong signature `rx_bad_sig`, a timestamp more than a minute behind this
  side's signing clock `rx_sig_stale`, one not newer than its stream's last (link id,
  system, component) `rx_sig_replay`. The signature is checked before the timestamp is
  recorded, so a forged frame cannot move a stream's clock forward (pymavlink's
  `check_signature` records first);
- `accounting` (`Accounting`): what one outcome counts. "frame": each *frame candidate* (a
  datagram's first byte, or the byte after the previous frame) ends in exactly one outcome and
  the good frames of a datagram are kept, so

    rx_frames == accepted + rx_bad_magic + rx_truncated + rx_bad_incompat + rx_unknown_msgid
                 + rx_bad_crc + rx_unsigned + rx_bad_sig + rx_sig_stale + rx_sig_replay
                 + rx_not_whitelisted + rx_decode_error + nan_dropped + rx_out_of_range

  "datagram": a datagram is taken whole or not at all, counted once under its first rejection
  (`rx_not_whitelisted` only when no frame was read: unread frames are skipped), so the same
  sum equals `rx_datagrams`.

After a frame whose length field was used (unknown id, bad CRC, signed, not whitelisted, ...)
parsing goes on after it; a bad start byte, a truncation or unknown incompat flags end the
datagram (nothing after them can be trusted); an empty datagram is a frame cut at byte 0. Only
whitelisted messages whose floats are all finite and whose values are in range are accepted.

The accepted messages become project values in `mavlink.telemetry` (samples, range sweeps,
the NED-to-room frame maps).
"""

from __future__ import annotations

import hashlib
import hmac
import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Literal, get_args

from pymavlink.dialects.v20 import common as mavlink

from groundstation.types import Command, limited_command

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
HEADER_V1 = 6
HEADER_V2 = 10
CRC_LEN = 2
SIGNATURE_LEN = 13  # link id (1), timestamp (6), signature (6)
SIG_BYTES = 6
SIGNING_TICKS_PER_S = 100_000  # the signing timestamp counts 10 µs since 2015-01-01 UTC
STALE_TICKS = 60 * SIGNING_TICKS_PER_S  # a signed frame more than a minute behind is stale
IFLAG_SIGNED = 0x01

WHITELIST: frozenset[str] = frozenset(
    {
        "HEARTBEAT",
        "SYS_STATUS",
        "ATTITUDE",
        "LOCAL_POSITION_NED",
        "OPTICAL_FLOW",
        "EXTENDED_SYS_STATE",
        "COMMAND_ACK",
        "OBSTACLE_DISTANCE",
        "VIDEO_STREAM_INFORMATION",
        "STATUSTEXT",
        "AUTOPILOT_VERSION",
    }
)
"""The messages the ground station reads; every other one is counted and dropped."""

Rejection = Literal["rx_bad_magic", "rx_truncated", "rx_bad_incompat", "rx_unknown_msgid",
                    "rx_bad_crc", "rx_unsigned", "rx_bad_sig", "rx_sig_stale", "rx_sig_replay",
                    "rx_not_whitelisted", "rx_decode_error", "nan_dropped", "rx_out_of_range"]
"""Every way a frame candidate (or a datagram) can be rejected: one counter each."""
Outcome = Literal["accepted"] | Rejection

Accounting = Literal["frame", "datagram"]
"""What one decoding outcome counts: a frame candidate, or a whole datagram (module note)."""

ZMode = Literal["signed", "throttle"]
"""MANUAL_CONTROL z: "signed" puts `up` in -1000..1000 (0 = hold altitude); "throttle" is the
RC-stick convention of PX4 and ArduPilot, 0..1000 with 500 = hold altitude."""

# SET_POSITION_TARGET_LOCAL_NED: velocities and the yaw rate used; position, acceleration and
# yaw ignored.
VELOCITY_YAW_RATE_MASK = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
# VISION_POSITION_ESTIMATE.covariance: the upper triangle of the 6 x 6 pose covariance (x, y,
# z, roll, pitch, yaw), row by row; these are the indices of its diagonal.
POSE_COVARIANCE_DIAGONAL = (0, 6, 11, 15, 18, 20)

# Values beyond these are not an indoor quadrotor: reject rather than fly on them.
MAX_POSITION_M = 1.0e4
MAX_SPEED_MPS = 100.0
MAX_RATE_RADPS = 35.0  # a gyro's full scale, 2000 deg/s
NORTH_ALIGNED_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL_INT}
)


@dataclass(slots=True)
class CodecCounters:
    """Every input and outcome of the codec (see the module note for the invariant).

    `accounting` is not a counter: it says whether `accepted` and the rejections count frame
    candidates or datagrams.
    """

    accounting: Accounting = "frame"
    rx_datagrams: int = 0
    rx_frames: int = 0
    accepted: int = 0
    rx_bad_magic: int = 0
    rx_truncated: int = 0
    rx_bad_incompat: int = 0
    rx_unknown_msgid: int = 0
    rx_bad_crc: int = 0
    rx_unsigned: int = 0  # signing on: a frame without a signature
    rx_bad_sig: int = 0
    rx_sig_stale: int = 0  # signed more than a minute before this side's clock
    rx_sig_replay: int = 0  # a timestamp its stream has already used
    rx_not_whitelisted: int = 0
    rx_decode_error: int = 0
    nan_dropped: int = 0
    rx_out_of_range: int = 0
    tx_frames: int = 0
    tx_nan_zeroed: int = 0  # a non-finite command sent as zero
    tx_clamped: int = 0  # a command outside [-1, 1] clamped

    REJECTIONS: ClassVar[tuple[Rejection, ...]] = get_args(Rejection)

    def rejected(self) -> int:
        return sum(getattr(self, name) for name in self.REJECTIONS)

    def balanced(self) -> bool:
        """The invariant: every frame candidate (or datagram) was accepted or rejected once."""
        judged = self.rx_frames if self.accounting == "frame" else self.rx_datagrams
        return judged == self.accepted + self.rejected()

    def count(self, outcome: Outcome) -> None:
        """One more `outcome`."""
        setattr(self, outcome, getattr(self, outcome) + 1)

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "accounting"}


@dataclass(frozen=True, slots=True)
class RxFrame:
    """One accepted frame: the pymavlink message and its bytes (for the .tlog)."""

    message: Any  # a pymavlink MAVLink_message subclass
    raw: bytes

    @property
    def msg_type(self) -> str:
        return str(self.message.get_type())

    @property
    def sysid(self) -> int:
        return int(self.message.get_srcSystem())

    @property
    def compid(self) -> int:
        return int(self.message.get_srcComponent())


# The floats the ground station reads from each message: they must be finite. (Others may
# legitimately carry NaN for "unknown" and are never used.)
_USED_FLOATS: dict[str, tuple[str, ...]] = {
    "HEARTBEAT": (),
    "SYS_STATUS": (),
    "ATTITUDE": ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"),
    "LOCAL_POSITION_NED": ("x", "y", "z", "vx", "vy", "vz"),
    "OPTICAL_FLOW": ("flow_comp_m_x", "flow_comp_m_y", "ground_distance"),
    "EXTENDED_SYS_STATE": (),
    "COMMAND_ACK": (),
    "OBSTACLE_DISTANCE": ("increment_f", "angle_offset"),
    "VIDEO_STREAM_INFORMATION": (),
    "STATUSTEXT": (),
    "AUTOPILOT_VERSION": (),
    # What the vehicle reads (`sim_bridge.mavlink.firmware`): COMMAND_LONG's params may be NaN
    # ("use the default"), so the vehicle checks the ones it uses itself.
    "MANUAL_CONTROL": (),
    "COMMAND_LONG": (),
    "SET_MODE": (),
    "SET_GPS_GLOBAL_ORIGIN": (),
    "PING": (),
    # The parameter protocol (sim_bridge.mavlink.param_protocol checks PARAM_SET's value).
    "PARAM_REQUEST_LIST": (),
    "PARAM_REQUEST_READ": (),
    "PARAM_SET": (),
    "FILE_TRANSFER_PROTOCOL": (),
    "SET_POSITION_TARGET_LOCAL_NED": (),  # unused fields may be NaN: the type mask says which
    "VISION_POSITION_ESTIMATE": ("x", "y", "z", "yaw"),
    "ODOMETRY": ("x", "y"),  # the vehicle fuses x, y; the rest may be NaN (unknown)
    "RC_CHANNELS_OVERRIDE": (),
}
# MANUAL_CONTROL: an axis at INT16_MAX is "not used"; any other value lies in +-1000.
AXIS_UNUSED = 32767
AXIS_FULL_SCALE = 1000


def _all_finite(message: Any) -> bool:
    return all(math.isfinite(getattr(message, name))
               for name in _USED_FLOATS[message.get_type()])


def _in_range(message: Any) -> bool:
    """Per-message sanity limits on values the ground station uses."""
    kind = message.get_type()
    if kind == "ATTITUDE":
        return bool(abs(message.roll) <= math.pi + 1e-3 and abs(message.pitch) <= math.pi + 1e-3
                    and abs(message.yaw) <= math.tau + 1e-3
                    and all(abs(v) <= MAX_RATE_RADPS for v in (
                        message.rollspeed, message.pitchspeed, message.yawspeed)))
    if kind == "LOCAL_POSITION_NED":
        return (all(abs(v) <= MAX_POSITION_M for v in (message.x, message.y, message.z))
                and all(abs(v) <= MAX_SPEED_MPS for v in (message.vx, message.vy, message.vz)))
    if kind == "OPTICAL_FLOW":
        return bool(abs(message.flow_comp_m_x) <= MAX_SPEED_MPS
                    and abs(message.flow_comp_m_y) <= MAX_SPEED_MPS
                    and message.ground_distance <= MAX_POSITION_M)
    if kind == "SYS_STATUS":
        return bool(-1 <= message.battery_remaining <= 100)
    if kind == "EXTENDED_SYS_STATE":
        return bool(message.landed_state <= mavlink.MAV_LANDED_STATE_LANDING)
    if kind == "OBSTACLE_DISTANCE":
        increment_deg = sector_increment_deg(message)
        return (0.0 < increment_deg <= 360.0 and abs(message.angle_offset) <= 360.0
                and message.max_distance > message.min_distance
                and (message.frame == mavlink.MAV_FRAME_BODY_FRD
                     or message.frame in NORTH_ALIGNED_FRAMES))
    if kind == "MANUAL_CONTROL":
        return all(v == AXIS_UNUSED or abs(v) <= AXIS_FULL_SCALE
                   for v in (message.x, message.y, message.z, message.r))
    return True


def sector_increment_deg(message: Any) -> float:
    """OBSTACLE_DISTANCE's sector width in degrees."""
    # increment_f (an extension) takes precedence when set, as common.xml says.
    return float(message.increment_f) if message.increment_f > 0 else float(message.increment)


class MavlinkCodec:
    """Decodes datagrams into accepted frames and encodes the ground station's messages.

    One instance per link: it owns the outgoing sequence number and the counters. The
    defaults are the ground station's; the vehicle passes its own (see the module note).
    """

    def __init__(self, *, sysid: int = 255, compid: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
                 whitelist: frozenset[str] = WHITELIST, accept_signed: bool = False,
                 accounting: Accounting = "frame", signing_key: bytes | None = None,
                 signing_timestamp: int = 0) -> None:
        """`signing_key`: sign and verify with it, outgoing timestamps from
        `signing_timestamp` (`mavlink.signing.first_timestamp`)."""
        unknown = sorted(whitelist - set(_USED_FLOATS))
        if unknown:
            raise ValueError(f"whitelist names messages outside the codec's set: {unknown}")
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        # Decodes frames already verified here (pymavlink would check them again).
        self._reader = mavlink.MAVLink(None)
        self._secret = signing_key
        if signing_key is not None:
            enable_signing(self._mav, signing_key, signing_timestamp)
        self._whitelist = whitelist
        self._accept_signed = accept_signed
        self._on_valid: Callable[[bytes], None] | None = None
        self._on_unread: Callable[[int, int, int], None] | None = None
        self.counters = CodecCounters(accounting)

    # ---- receive ------------------------------------------------------------------------

    def decode_datagram(self, data: bytes, on_valid: Callable[[bytes], None] | None = None,
                        on_unread: Callable[[int, int, int], None] | None = None,
                        ) -> list[RxFrame]:
        """Every accepted frame of one datagram, in order; never raises for bad bytes.

        `on_valid` sees every frame whose CRC checks, accepted or not (for the .tlog, and the
        vehicle's peers); `on_unread` the (system, component, message id) of each one that
        passed its signature check but is not whitelisted.
        """
        self._on_valid, self._on_unread = on_valid, on_unread
        c = self.counters
        c.rx_datagrams += 1
        frames: list[RxFrame] = []
        outcomes = self._frame_outcomes(data, frames)
        c.rx_frames += len(outcomes)
        if c.accounting == "frame":
            for outcome in outcomes:
                c.count(outcome)
            return frames
        dropped = [o for o in outcomes if o not in ("accepted", "rx_not_whitelisted")]
        if dropped or not frames:
            c.count(dropped[0] if dropped else "rx_not_whitelisted")
            return []
        c.count("accepted")
        return frames

    def _frame_outcomes(self, data: bytes, out: list[RxFrame]) -> list[Outcome]:
        """The outcome of each frame candidate of `data`, the accepted frames put in `out`."""
        if not data:
            return ["rx_truncated"]  # an empty datagram is a frame cut at byte 0
        outcomes: list[Outcome] = []
        offset: int | None = 0
        while offset is not None and offset < len(data):
            outcome, offset = self._decode_one(data, offset, out)
            outcomes.append(outcome)
        return outcomes

    def _decode_one(self, data: bytes, offset: int, out: list[RxFrame],
                    ) -> tuple[Outcome, int | None]:
        """Decode the frame at `offset`: its outcome and the offset after it (None: drop the
        rest of the datagram)."""
        remaining = len(data) - offset
        magic = data[offset]
        if magic == MAGIC_V2:
            header_len = HEADER_V2
        elif magic == MAGIC_V1:
            header_len = HEADER_V1
        else:
            return "rx_bad_magic", None
        if remaining < header_len:
            return "rx_truncated", None
        payload_len = data[offset + 1]
        signed = False
        if magic == MAGIC_V2:
            incompat = data[offset + 2]
            if incompat & ~IFLAG_SIGNED:
                return "rx_bad_incompat", None
            signed = bool(incompat & IFLAG_SIGNED)
            msgid = data[offset + 7] | data[offset + 8] << 8 | data[offset + 9] << 16
        else:
            msgid = data[offset + 5]
        crc_end = offset + header_len + payload_len
        end = crc_end + CRC_LEN + (SIGNATURE_LEN if signed else 0)
        if end > len(data):
            return "rx_truncated", None
        cls = mavlink.mavlink_map.get(msgid)
        if cls is None:
            return "rx_unknown_msgid", end
        crc = mavlink.x25crc(data[offset + 1:crc_end])
        crc.accumulate(bytes((cls.crc_extra,)))
        if crc.crc != data[crc_end] | data[crc_end + 1] << 8:
            return "rx_bad_crc", end
        raw = bytes(data[offset:end])
        if self._on_valid is not None:
            self._on_valid(raw)
        if self._secret is not None:
            rejection = self._signature_rejection(raw, signed)
            if rejection is not None:
                return rejection, end
        elif signed and not self._accept_signed:  # no key is configured: it cannot be verified
            return "rx_bad_sig", end
        if cls.msgname not in self._whitelist:
            if self._on_unread is not None:
                ids = raw[5:7] if magic == MAGIC_V2 else raw[3:5]  # system, component
                self._on_unread(ids[0], ids[1], msgid)
            return "rx_not_whitelisted", end
        try:
            message = self._reader.decode(bytearray(raw))
        except mavlink.MAVError:
            return "rx_decode_error", end
        if not _all_finite(message):
            return "nan_dropped", end
        if not _in_range(message):
            return "rx_out_of_range", end
        out.append(RxFrame(message, raw))
        return "accepted", end

    def _signature_rejection(self, raw: bytes, signed: bool) -> Rejection | None:
        """Why a frame is not signed by our key now (None: it is; its stream moves on)."""
        if not signed:
            return "rx_unsigned"
        assert self._secret is not None
        expected = hashlib.sha256(self._secret + raw[:-SIG_BYTES]).digest()[:SIG_BYTES]
        if not hmac.compare_digest(expected, raw[-SIG_BYTES:]):
            return "rx_bad_sig"
        state = self._mav.signing
        timestamp = int.from_bytes(raw[-SIGNATURE_LEN + 1:-SIG_BYTES], "little")
        if timestamp + STALE_TICKS < state.timestamp:
            return "rx_sig_stale"
        stream = (raw[-SIGNATURE_LEN], raw[5], raw[6])  # link id, system, component
        if timestamp <= state.stream_timestamps.get(stream, -1):
            return "rx_sig_replay"
        state.stream_timestamps[stream] = timestamp
        state.timestamp = max(state.timestamp, timestamp)  # as pymavlink: follow the peer
        return None

    @property
    def signing_timestamp(self) -> int:
        """The next outgoing signing timestamp (persist it when the link closes)."""
        return int(self._mav.signing.timestamp)

    # ---- send ---------------------------------------------------------------------------

    def _pack(self, message: Any) -> bytes:
        frame = bytes(message.pack(self._mav))
        self._mav.seq = (self._mav.seq + 1) % 256
        self.counters.tx_frames += 1
        return frame

    def heartbeat(self) -> bytes:
        """The ground station's heartbeat: a GCS with no autopilot, active."""
        return self._pack(self._mav.heartbeat_encode(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE))

    def limit(self, cmd: Command) -> Command:
        """`limited_command`, counted: a non-finite command as `tx_nan_zeroed`, a clamped
        one as `tx_clamped`."""
        safe = limited_command(cmd)
        if not cmd.is_finite():
            self.counters.tx_nan_zeroed += 1
        elif safe != cmd:
            self.counters.tx_clamped += 1
        return safe

    def manual_control(self, cmd: Command, target_system: int, *, z_mode: ZMode = "signed",
                       ) -> bytes:
        """MANUAL_CONTROL for a normalized body-frame command.

        x = forward, y = right = -left, z = up (see `ZMode`), r = yaw clockwise = -yaw_ccw,
        each scaled to -1000..1000. A non-finite command goes out as zero, counted.
        """
        safe = self.limit(cmd)
        z = round(1000 * safe.up) if z_mode == "signed" else round(500 + 500 * safe.up)
        return self._pack(self._mav.manual_control_encode(
            target_system, round(1000 * safe.forward), round(-1000 * safe.left), z,
            round(-1000 * safe.yaw_ccw), 0))

    def velocity_setpoint(self, target_system: int, target_component: int, *, frame: int,
                          velocity_mps: tuple[float, float, float], yaw_rate_cw_rad_s: float,
                          time_boot_ms: int) -> bytes:
        """SET_POSITION_TARGET_LOCAL_NED with velocities (x, y, z of `frame`: north/forward,
        east/right, down) and a yaw rate (clockwise positive); the rest ignored."""
        vx, vy, vz = velocity_mps
        return self._pack(self._mav.set_position_target_local_ned_encode(
            time_boot_ms, target_system, target_component, frame, VELOCITY_YAW_RATE_MASK,
            0, 0, 0, vx, vy, vz, 0, 0, 0, 0, yaw_rate_cw_rad_s))

    def vision_position_estimate(self, usec: int, position_ned_m: tuple[float, float, float],
                                 attitude_rad: tuple[float, float, float],
                                 variances: tuple[float, float, float, float, float, float],
                                 ) -> bytes:
        """VISION_POSITION_ESTIMATE: a pose in local NED (roll, pitch, yaw as in ATTITUDE)
        with the diagonal of its covariance (x, y, z in m^2, roll, pitch, yaw in rad^2)."""
        covariance = [0.0] * 21
        for index, variance in zip(POSE_COVARIANCE_DIAGONAL, variances, strict=True):
            covariance[index] = variance
        return self._pack(self._mav.vision_position_estimate_encode(
            usec, *position_ned_m, *attitude_rad, covariance, 0))

    def gps_global_origin(self, target_system: int, latitude_e7: int, longitude_e7: int,
                          altitude_mm: int) -> bytes:
        """SET_GPS_GLOBAL_ORIGIN: where the vehicle's local NED frame is anchored."""
        return self._pack(self._mav.set_gps_global_origin_encode(
            target_system, latitude_e7, longitude_e7, altitude_mm))

    def command_long(self, target_system: int, target_component: int, command: int,
                     params: tuple[float, float, float, float, float, float, float],
                     confirmation: int) -> bytes:
        """COMMAND_LONG; `confirmation` is 0 on the first try and counts the re-sends."""
        if not all(math.isfinite(p) for p in params):
            raise ValueError(f"{command_name(command)}: non-finite parameter in {params}")
        return self._pack(self._mav.command_long_encode(
            target_system, target_component, command, confirmation, *params))


def enable_signing(mav: Any, secret: bytes, timestamp: int, link_id: int = 0) -> None:
    """Sign every frame `mav` (a pymavlink MAVLink object) packs from now on."""
    mav.signing.secret_key = secret
    mav.signing.link_id = link_id
    mav.signing.timestamp = timestamp
    mav.signing.sign_outgoing = True


def command_name(command: int) -> str:
    """The MAV_CMD name of a command id (or the id when the dialect does not know it)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return str(entry.name) if entry is not None else f"MAV_CMD {command}"


def result_name(result: int) -> str:
    """The MAV_RESULT name of a COMMAND_ACK result."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return str(entry.name) if entry is not None else f"MAV_RESULT {result}"


def is_vehicle_heartbeat(message: Any) -> bool:
    """A vehicle is recognised by its autopilot, never by its component id."""
    return bool(message.get_type() == "HEARTBEAT"
                and message.autopilot != mavlink.MAV_AUTOPILOT_INVALID
                and message.type != mavlink.MAV_TYPE_GCS)
