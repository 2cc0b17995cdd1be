"""MAVLink codec: datagram bytes ⇄ project values. Pure: no sockets, no clock reads.

pymavlink's generated dialect (`pymavlink.dialects.v20.common`) is the encoder and the payload
decoder; the framing in front of it is done here so that every way a datagram can be wrong
lands in exactly one named counter. Each *frame candidate* (a datagram's first byte, or the
byte after the previous frame) ends in exactly one outcome, so

    rx_frames == accepted + rx_bad_magic + rx_truncated + rx_bad_incompat + rx_unknown_msgid
                 + rx_bad_crc + rx_bad_sig + rx_not_whitelisted + rx_decode_error
                 + nan_dropped + rx_out_of_range

After a frame whose length field was used (unknown id, bad CRC, signed, not whitelisted, ...)
parsing goes on after it; a bad start byte, a truncation or unknown incompat flags end the
datagram (nothing after them can be trusted). Only whitelisted messages whose floats are all
finite and whose values are in range are accepted.

Frames. MAVLink is NED with a front-right-down body; the project's room frame is x, y on the
floor, z up, yaw counter-clockwise (docs/frames.md). The ground station takes room +x as
north, so room +y is west: (x, y, z) = (north, -east, -down) and yaw_room = -yaw_ned. Both
maps are their own inverse. Roll and pitch are the ATTITUDE convention in both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, ClassVar, Literal

from pymavlink.dialects.v20 import common as mavlink

from groundstation.types import (
    Command,
    FlightState,
    RangeReading,
    Telemetry,
    limited_command,
    wrap_angle_rad,
)

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
HEADER_V1 = 6
HEADER_V2 = 10
CRC_LEN = 2
SIGNATURE_LEN = 13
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
    }
)
"""The messages the ground station reads; every other one is counted and dropped."""

ZMode = Literal["signed", "throttle"]
"""MANUAL_CONTROL z: "signed" puts `up` in -1000..1000 (0 = hold altitude); "throttle" is the
RC-stick convention of PX4 and ArduPilot, 0..1000 with 500 = hold altitude."""

UINT16_MAX = 65535
# Values beyond these are not an indoor quadrotor: reject rather than fly on them.
MAX_POSITION_M = 1.0e4
MAX_SPEED_MPS = 100.0
NORTH_ALIGNED_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_GLOBAL_INT}
)


def room_yaw_from_ned_yaw(yaw_rad: float) -> float:
    """Yaw in the room frame from a NED yaw (clockwise from north), wrapped to (-pi, pi].

    The room's +x is north and yaw is counter-clockwise, so yaw_room = -yaw_ned. The map is
    its own inverse: `room_yaw_from_ned_yaw(yaw_room)` is the NED yaw.
    """
    return wrap_angle_rad(-yaw_rad)


def room_from_ned(north: float, east: float, down: float) -> tuple[float, float, float]:
    """A NED vector (position or velocity) in the room frame: (north, -east, -down).

    Its own inverse, like `room_yaw_from_ned_yaw`.
    """
    return north, -east, -down


def heading_frame(x_room: float, y_room: float, yaw_room_rad: float) -> tuple[float, float]:
    """A horizontal room-frame vector in the heading frame: (forward, left)."""
    c, s = math.cos(yaw_room_rad), math.sin(yaw_room_rad)
    return c * x_room + s * y_room, -s * x_room + c * y_room


@dataclass(slots=True)
class CodecCounters:
    """Every input and outcome of the codec (see the module note for the invariant)."""

    rx_datagrams: int = 0
    rx_frames: int = 0
    accepted: int = 0
    rx_bad_magic: int = 0
    rx_truncated: int = 0
    rx_bad_incompat: int = 0
    rx_unknown_msgid: int = 0
    rx_bad_crc: int = 0
    rx_bad_sig: int = 0
    rx_not_whitelisted: int = 0
    rx_decode_error: int = 0
    nan_dropped: int = 0
    rx_out_of_range: int = 0
    tx_frames: int = 0
    tx_nan_zeroed: int = 0  # a non-finite command sent as zero
    tx_clamped: int = 0  # a command outside [-1, 1] clamped

    REJECTIONS: ClassVar[tuple[str, ...]] = (
        "rx_bad_magic",
        "rx_truncated",
        "rx_bad_incompat",
        "rx_unknown_msgid",
        "rx_bad_crc",
        "rx_bad_sig",
        "rx_not_whitelisted",
        "rx_decode_error",
        "nan_dropped",
        "rx_out_of_range",
    )

    def rejected(self) -> int:
        return sum(getattr(self, name) for name in self.REJECTIONS)

    def balanced(self) -> bool:
        """The invariant: every frame candidate was accepted or rejected exactly once."""
        return self.rx_frames == self.accepted + self.rejected()

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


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
    "ATTITUDE": ("roll", "pitch", "yaw"),
    "LOCAL_POSITION_NED": ("x", "y", "z", "vx", "vy", "vz"),
    "OPTICAL_FLOW": ("flow_comp_m_x", "flow_comp_m_y", "ground_distance"),
    "EXTENDED_SYS_STATE": (),
    "COMMAND_ACK": (),
    "OBSTACLE_DISTANCE": ("increment_f", "angle_offset"),
    "VIDEO_STREAM_INFORMATION": (),
    "STATUSTEXT": (),
}


def _all_finite(message: Any) -> bool:
    return all(math.isfinite(getattr(message, name))
               for name in _USED_FLOATS[message.get_type()])


def _in_range(message: Any) -> bool:
    """Per-message sanity limits on values the ground station uses."""
    kind = message.get_type()
    if kind == "ATTITUDE":
        return bool(abs(message.roll) <= math.pi + 1e-3 and abs(message.pitch) <= math.pi + 1e-3
                    and abs(message.yaw) <= math.tau + 1e-3)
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
        increment_deg = _increment_deg(message)
        return (0.0 < increment_deg <= 360.0 and abs(message.angle_offset) <= 360.0
                and message.max_distance > message.min_distance
                and (message.frame == mavlink.MAV_FRAME_BODY_FRD
                     or message.frame in NORTH_ALIGNED_FRAMES))
    return True


def _increment_deg(message: Any) -> float:
    # increment_f (an extension) takes precedence when set, as common.xml says.
    return float(message.increment_f) if message.increment_f > 0 else float(message.increment)


class MavlinkCodec:
    """Decodes datagrams into accepted frames and encodes the ground station's messages.

    One instance per link: it owns the outgoing sequence number and the counters.
    """

    def __init__(self, *, sysid: int = 255, compid: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
                 whitelist: frozenset[str] = WHITELIST) -> None:
        unknown = sorted(whitelist - set(_USED_FLOATS))
        if unknown:
            raise ValueError(f"whitelist names messages outside the codec's set: {unknown}")
        self._mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self._whitelist = whitelist
        self._on_valid: Callable[[bytes], None] | None = None
        self.counters = CodecCounters()

    # ---- receive ------------------------------------------------------------------------

    def decode_datagram(self, data: bytes, on_valid: Callable[[bytes], None] | None = None,
                        ) -> list[RxFrame]:
        """Every accepted frame of one datagram, in order; never raises for bad bytes.

        `on_valid` sees every frame whose CRC checks, accepted or not (for the .tlog).
        """
        self._on_valid = on_valid
        c = self.counters
        c.rx_datagrams += 1
        frames: list[RxFrame] = []
        offset = 0
        while True:
            if offset == len(data):
                if offset == 0:  # an empty datagram is a frame cut at byte 0
                    c.rx_frames += 1
                    c.rx_truncated += 1
                return frames
            c.rx_frames += 1
            end = self._decode_one(data, offset, frames)
            if end is None:
                return frames
            offset = end

    def _decode_one(self, data: bytes, offset: int, out: list[RxFrame]) -> int | None:
        """Decode the frame at `offset`; the offset after it, or None to drop the rest."""
        c = self.counters
        remaining = len(data) - offset
        magic = data[offset]
        if magic == MAGIC_V2:
            header_len = HEADER_V2
        elif magic == MAGIC_V1:
            header_len = HEADER_V1
        else:
            c.rx_bad_magic += 1
            return None
        if remaining < header_len:
            c.rx_truncated += 1
            return None
        payload_len = data[offset + 1]
        signed = False
        if magic == MAGIC_V2:
            incompat = data[offset + 2]
            if incompat & ~IFLAG_SIGNED:
                c.rx_bad_incompat += 1
                return None
            signed = bool(incompat & IFLAG_SIGNED)
            msgid = data[offset + 7] | data[offset + 8] << 8 | data[offset + 9] << 16
        else:
            msgid = data[offset + 5]
        crc_end = offset + header_len + payload_len
        end = crc_end + CRC_LEN + (SIGNATURE_LEN if signed else 0)
        if end > len(data):
            c.rx_truncated += 1
            return None
        cls = mavlink.mavlink_map.get(msgid)
        if cls is None:
            c.rx_unknown_msgid += 1
            return end
        crc = mavlink.x25crc(data[offset + 1:crc_end])
        crc.accumulate(bytes((cls.crc_extra,)))
        if crc.crc != data[crc_end] | data[crc_end + 1] << 8:
            c.rx_bad_crc += 1
            return end
        raw = bytes(data[offset:end])
        if self._on_valid is not None:
            self._on_valid(raw)
        if signed:  # signing is not configured: a signed frame cannot be verified
            c.rx_bad_sig += 1
            return end
        if cls.msgname not in self._whitelist:
            c.rx_not_whitelisted += 1
            return end
        try:
            message = self._mav.decode(bytearray(raw))
        except mavlink.MAVError:
            c.rx_decode_error += 1
            return end
        if not _all_finite(message):
            c.nan_dropped += 1
            return end
        if not _in_range(message):
            c.rx_out_of_range += 1
            return end
        c.accepted += 1
        out.append(RxFrame(message, raw))
        return end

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

    def manual_control(self, cmd: Command, target_system: int, *, z_mode: ZMode = "signed",
                       ) -> bytes:
        """MANUAL_CONTROL for a normalized body-frame command.

        x = forward, y = right = -left, z = up (see `ZMode`), r = yaw clockwise = -yaw_ccw,
        each scaled to -1000..1000. A non-finite command goes out as zero, counted.
        """
        safe = limited_command(cmd)
        if not cmd.is_finite():
            self.counters.tx_nan_zeroed += 1
        elif safe != cmd:
            self.counters.tx_clamped += 1
        z = round(1000 * safe.up) if z_mode == "signed" else round(500 + 500 * safe.up)
        return self._pack(self._mav.manual_control_encode(
            target_system, round(1000 * safe.forward), round(-1000 * safe.left), z,
            round(-1000 * safe.yaw_ccw), 0))

    def command_long(self, target_system: int, target_component: int, command: int,
                     params: tuple[float, float, float, float, float, float, float],
                     confirmation: int) -> bytes:
        """COMMAND_LONG; `confirmation` is 0 on the first try and counts the re-sends."""
        if not all(math.isfinite(p) for p in params):
            raise ValueError(f"{command_name(command)}: non-finite parameter in {params}")
        return self._pack(self._mav.command_long_encode(
            target_system, target_component, command, confirmation, *params))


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


_LANDED_STATES = {
    mavlink.MAV_LANDED_STATE_ON_GROUND: FlightState.LANDED,
    mavlink.MAV_LANDED_STATE_IN_AIR: FlightState.FLYING,
    mavlink.MAV_LANDED_STATE_TAKEOFF: FlightState.TAKING_OFF,
    mavlink.MAV_LANDED_STATE_LANDING: FlightState.LANDING,
}


@dataclass(frozen=True, slots=True)
class _Motion:
    """Where the velocities and the altitude of a sample come from, as received."""

    time_s: float
    altitude_m: float
    vz_mps: float
    vx_mps: float  # room frame (rotated by the yaw at sample time) or body frame
    vy_mps: float
    body_frame: bool


class TelemetryAssembler:
    """Merges one vehicle's latest messages into `Telemetry` samples.

    ATTITUDE gives the attitude; LOCAL_POSITION_NED (the autopilot's own estimate) gives the
    altitude (-z) and the velocities, rotated into the heading frame with the latest yaw;
    without a LOCAL_POSITION_NED in the last `position_fresh_s`, OPTICAL_FLOW gives them
    instead: forward = flow_comp_m_x, left = -flow_comp_m_y, altitude = ground_distance, and
    the climb rate is the first difference of ground_distance on the vehicle's clock.
    HEARTBEAT gives the armed flag, SYS_STATUS the battery, EXTENDED_SYS_STATE the flight
    state; without EXTENDED_SYS_STATE the vehicle counts as flying when armed and above
    `flying_altitude_m`. A sample is produced on each ATTITUDE or velocity message once both
    kinds have been seen.
    """

    def __init__(self, *, flying_altitude_m: float = 0.3, position_fresh_s: float = 1.0,
                 ) -> None:
        self._flying_altitude_m = flying_altitude_m
        self._position_fresh_s = position_fresh_s
        self._attitude: Any = None
        self._attitude_s = 0.0
        self._motion: _Motion | None = None
        self._position_s = -math.inf
        self._flow: tuple[int, float] | None = None  # (time_usec, ground_distance) of the last
        self._armed = False
        self._emergency = False
        self._battery_pct: float | None = None
        self._landed_state: FlightState | None = None

    @property
    def yaw_ned_rad(self) -> float | None:
        """The latest NED yaw, for north-aligned range sweeps."""
        return None if self._attitude is None else float(self._attitude.yaw)

    @property
    def armed(self) -> bool:
        return self._armed

    def update(self, message: Any, now_s: float) -> Telemetry | None:
        kind = message.get_type()
        if kind == "HEARTBEAT":
            self._armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self._emergency = message.system_status == mavlink.MAV_STATE_EMERGENCY
        elif kind == "SYS_STATUS":
            remaining = message.battery_remaining
            self._battery_pct = None if remaining < 0 else float(remaining)
        elif kind == "EXTENDED_SYS_STATE":
            self._landed_state = _LANDED_STATES.get(message.landed_state)
        elif kind == "ATTITUDE":
            self._attitude, self._attitude_s = message, now_s
            return self._sample()
        elif kind == "LOCAL_POSITION_NED":
            north, west, up = room_from_ned(message.vx, message.vy, message.vz)
            self._motion = _Motion(now_s, -float(message.z), up, north, west, body_frame=False)
            self._position_s = now_s
            return self._sample()
        elif kind == "OPTICAL_FLOW" and now_s - self._position_s > self._position_fresh_s:
            self._motion = self._flow_motion(message, now_s)
            return self._sample()
        return None

    def _flow_motion(self, message: Any, now_s: float) -> _Motion:
        previous = self._motion
        distance_m = float(message.ground_distance)
        if distance_m < 0:  # negative: distance unknown
            distance_m = previous.altitude_m if previous is not None else 0.0
        vz_mps = previous.vz_mps if previous is not None else 0.0
        if self._flow is not None and message.ground_distance >= 0:
            dt_s = (message.time_usec - self._flow[0]) * 1e-6
            if 0.0 < dt_s <= 1.0:
                vz_mps = (distance_m - self._flow[1]) / dt_s
        if message.ground_distance >= 0:
            self._flow = (int(message.time_usec), distance_m)
        return _Motion(now_s, distance_m, vz_mps, float(message.flow_comp_m_x),
                       -float(message.flow_comp_m_y), body_frame=True)

    def _sample(self) -> Telemetry | None:
        att, motion = self._attitude, self._motion
        if att is None or motion is None:
            return None
        yaw_room = room_yaw_from_ned_yaw(att.yaw)
        if motion.body_frame:
            forward, left = motion.vx_mps, motion.vy_mps
        else:
            forward, left = heading_frame(motion.vx_mps, motion.vy_mps, yaw_room)
        return Telemetry(
            time_s=min(self._attitude_s, motion.time_s),
            roll_rad=float(att.roll),
            pitch_rad=float(att.pitch),
            yaw_rad=yaw_room,
            altitude_m=motion.altitude_m,
            vx_body_mps=forward,
            vy_body_mps=left,
            vz_mps=motion.vz_mps,
            battery_pct=self._battery_pct,
            armed=self._armed,
            flight_state=self._flight_state(motion.altitude_m),
        )

    def _flight_state(self, altitude_m: float) -> FlightState:
        if self._emergency:
            return FlightState.EMERGENCY
        if self._landed_state is not None:
            return self._landed_state
        flying = self._armed and altitude_m > self._flying_altitude_m
        return FlightState.FLYING if flying else FlightState.LANDED


def range_reading(message: Any, *, time_s: float, yaw_ned_rad: float | None,
                  ) -> RangeReading | None:
    """OBSTACLE_DISTANCE as a body-relative sweep; None for a north-aligned sweep before any
    attitude is known (it cannot be turned into the body frame yet).

    Sector i covers angle_offset + i * increment degrees, clockwise from forward (BODY_FRD)
    or from north; distances are centimetres, UINT16_MAX = no reading, max_distance + 1 =
    nothing seen, below min_distance = no reading.
    """
    if message.frame == mavlink.MAV_FRAME_BODY_FRD:
        reference_cw_rad = 0.0
    elif yaw_ned_rad is None:
        return None
    else:
        reference_cw_rad = -yaw_ned_rad  # north-aligned: subtract the heading
    increment_deg = _increment_deg(message)
    bearings: list[float] = []
    distances: list[float] = []
    clear: list[float] = []
    for i, distance_cm in enumerate(message.distances):
        sector_deg = message.angle_offset + i * increment_deg
        if i * increment_deg >= 360.0 or distance_cm == UINT16_MAX:
            continue
        bearing_rad = wrap_angle_rad(-(math.radians(sector_deg) + reference_cw_rad))
        if distance_cm > message.max_distance:
            clear.append(bearing_rad)
        elif distance_cm >= message.min_distance:
            bearings.append(bearing_rad)
            distances.append(distance_cm / 100.0)
    return RangeReading(
        time_s=time_s,
        bearings_rad=tuple(bearings),
        distances_m=tuple(distances),
        clear_bearings_rad=tuple(clear),
        min_range_m=message.min_distance / 100.0,
        max_range_m=message.max_distance / 100.0,
        sector_width_rad=math.radians(increment_deg),
    )
