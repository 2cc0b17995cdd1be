"""AR.Drone 2.0 navdata (UDP 5554): decoder with counted rejection, encoder, CONFIG handshake.

Packet layout (spec `ardrone-protocol.md` §2.3, all little-endian): magic 0x55667788, the
32 state bits, the sequence number, the vision flag, then options (uint16 tag, uint16 size
including those 4 bytes, data), the last one always the checksum option (tag 0xFFFF, size 8,
the uint32 sum of every byte before it).

Units are converted here and nowhere else (docs/frames.md). The drone reports attitude in
millidegrees and velocities in mm/s in its front-right-down body frame, with psi clockwise
(the conversion AutonomyLab/ardrone_autonomy's driver applies for its REP 103 odometry):

| wire (demo option)      | project value     | conversion                      |
| ----------------------- | ----------------- | ------------------------------- |
| phi, mdeg (right down)  | `roll_rad`        | radians(phi / 1000)             |
| theta, mdeg (nose up)   | `pitch_rad`       | radians(theta / 1000)           |
| psi, mdeg (clockwise)   | `yaw_rad`         | wrap(-radians(psi / 1000))      |
| altitude, mm            | `altitude_m`      | altitude / 1000                 |
| vx, mm/s (forward)      | `vx_body_mps`     | vx / 1000                       |
| vy, mm/s (right)        | `vy_body_mps`     | -vy / 1000 (left positive)      |
| vz, mm/s (down)         | `vz_mps`          | -vz / 1000 (up positive)        |

`NavdataDecoder` is the receiving side: every packet ends accepted or in exactly one
rejection counter. `encode_navdata` is the emulator's sending side, and `ConfigHandshake`
runs the CONFIG → ACK bit → CTRL 5 → bit cleared exchange that every CONFIG needs.
"""

from __future__ import annotations

import enum
import math
import struct
from collections import deque
from dataclasses import dataclass, field, fields

from groundstation.errors import InputError
from groundstation.link.ardrone.at import AtCommand, Config, ConfigIds, ControlMode, Ctrl, config
from groundstation.types import FlightState, wrap_angle_rad

NAVDATA_MAGIC = 0x55667788
NAVDATA_MAGIC_ALT = 0x55667789  # also accepted by the npm ar-drone parser
NAVDATA_MAX_BYTES = 4096  # NAVDATA_MAX_SIZE, navdata_common.h
NAVDATA_WAKE_UP = b"\x01\x00\x00\x00"
"""What the SDK sends to port 5554 to start the stream (the drone answers any datagram)."""

TAG_DEMO = 0
TAG_CHECKSUM = 0xFFFF
DEMO_OPTION_BYTES = 148  # sizeof(navdata_demo_t), header included
DEMO_OPTIONS_MASK = 1 << TAG_DEMO
"""`general:navdata_options` value that asks for the demo option only."""

SEQUENCE_REORDER_WINDOW = 1000
"""A packet this many numbers or more behind the last one is a restarted drone, not a late
packet (1,000 is 5 s of full-mode navdata; no network reorders that deep)."""

# Bounds past which a demo value is corrupt, not a measurement.
ANGLE_LIMIT_MDEG = 360_000.0
SPEED_LIMIT_MMPS = 100_000.0  # 100 m/s
ALTITUDE_LIMIT_MM = 1_000_000  # 1 km (altitude_max accepts up to 100 m)
BATTERY_LIMIT_PCT = 100

_HEADER = struct.Struct("<IIII")
_OPTION_HEADER = struct.Struct("<HH")
_CHECKSUM = struct.Struct("<HHI")
_DEMO = struct.Struct("<HHIIfffifff")  # tag, size, ctrl_state, battery, theta..psi, alt, vx..vz
_CHECKSUM_OPTION_BYTES = _CHECKSUM.size  # 8


class DroneState(enum.IntFlag):
    """The 32 state bits of every navdata header (ARDroneLib config.h)."""

    FLYING = 1 << 0
    VIDEO_ENABLED = 1 << 1
    VISION_ENABLED = 1 << 2
    ANGULAR_SPEED_CONTROL = 1 << 3  # 0 = euler-angle control
    ALTITUDE_CONTROL = 1 << 4
    START_BUTTON = 1 << 5
    COMMAND_ACK = 1 << 6  # a CONFIG was received; cleared by CTRL 5
    CAMERA_READY = 1 << 7
    TRAVELLING = 1 << 8
    USB_READY = 1 << 9
    NAVDATA_DEMO = 1 << 10
    NAVDATA_BOOTSTRAP = 1 << 11  # no options but the checksum
    MOTORS_PROBLEM = 1 << 12
    COM_LOST = 1 << 13
    SOFTWARE_FAULT = 1 << 14
    LOW_BATTERY = 1 << 15
    USER_EMERGENCY_LANDING = 1 << 16
    TIMER_ELAPSED = 1 << 17
    MAGNETOMETER_NEEDS_CALIBRATION = 1 << 18
    ANGLES_OUT_OF_RANGE = 1 << 19
    TOO_MUCH_WIND = 1 << 20
    ULTRASOUND_DEAF = 1 << 21
    CUTOUT_DETECTED = 1 << 22
    PIC_VERSION_OK = 1 << 23
    ATCODEC_THREAD_ON = 1 << 24
    NAVDATA_THREAD_ON = 1 << 25
    VIDEO_THREAD_ON = 1 << 26
    ACQUISITION_THREAD_ON = 1 << 27
    CONTROL_WATCHDOG = 1 << 28  # control loop late by more than 5 ms
    ADC_WATCHDOG = 1 << 29
    COM_WATCHDOG = 1 << 30  # no command for 50 ms: send COMWDG, restart the AT count
    EMERGENCY = 1 << 31


class ControlState(enum.IntEnum):
    """Major control states, the high half of the demo option's ctrl_state."""

    DEFAULT = 0
    INIT = 1
    LANDED = 2
    FLYING = 3
    HOVERING = 4
    TEST = 5
    TRANS_TAKEOFF = 6
    TRANS_GOTOFIX = 7
    TRANS_LANDING = 8
    TRANS_LOOPING = 9


@dataclass(frozen=True, slots=True)
class DemoData:
    """The demo option (tag 0), in the project's units and frames (module table)."""

    control_state: int  # a ControlState value
    control_minor: int  # its minor state (FLYING: 0 OK, 1 LOST_ALT, ...)
    battery_pct: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    altitude_m: float
    vx_body_mps: float
    vy_body_mps: float
    vz_mps: float


@dataclass(frozen=True, slots=True)
class Navdata:
    """One accepted navdata packet. `option_tags` lists the tags of its options in order
    (the checksum left out); options other than the demo are skipped by their size."""

    state: DroneState
    sequence: int
    vision_flag: int
    demo: DemoData | None
    option_tags: tuple[int, ...]


class Rejection(enum.Enum):
    """Why a packet was discarded; each value is the name of its `NavdataCounters` field."""

    TOO_LONG = "too_long"  # over NAVDATA_MAX_BYTES
    BAD_MAGIC = "bad_magic"
    TRUNCATED = "truncated"  # ends inside the header, an option header, or before a checksum
    BAD_OPTION_SIZE = "bad_option_size"  # size < 4, past the end, wrong demo / checksum size
    BAD_CHECKSUM = "bad_checksum"
    BAD_VALUE = "bad_value"  # NaN, Inf or absurd demo values, unknown control state
    STALE_SEQUENCE = "stale_sequence"  # not above the last accepted sequence


@dataclass(slots=True)
class NavdataCounters:
    """Every packet given to `NavdataDecoder.decode` is counted in exactly one field."""

    accepted: int = 0
    too_long: int = 0
    bad_magic: int = 0
    truncated: int = 0
    bad_option_size: int = 0
    bad_checksum: int = 0
    bad_value: int = 0
    stale_sequence: int = 0

    def packets(self) -> int:
        return sum(getattr(self, f.name) for f in fields(self))


def flight_state(navdata: Navdata) -> FlightState:
    """What the drone says it is doing: the emergency bit first, then the demo's control
    state, then (bootstrap packets have no demo) the flying bit."""
    if navdata.state & DroneState.EMERGENCY:
        return FlightState.EMERGENCY
    if navdata.demo is None:
        return FlightState.FLYING if navdata.state & DroneState.FLYING else FlightState.UNKNOWN
    match navdata.demo.control_state:
        case ControlState.DEFAULT | ControlState.INIT | ControlState.LANDED:
            return FlightState.LANDED
        case ControlState.TRANS_TAKEOFF:
            return FlightState.TAKING_OFF
        case ControlState.TRANS_LANDING:
            return FlightState.LANDING
        case (
            ControlState.FLYING
            | ControlState.HOVERING
            | ControlState.TRANS_GOTOFIX
            | ControlState.TRANS_LOOPING
        ):
            return FlightState.FLYING
        case _:
            return FlightState.UNKNOWN


# --- decoding ---------------------------------------------------------------------------------


def _decode_demo(packet: bytes, offset: int) -> DemoData | Rejection:
    (_, _, ctrl_state, battery, theta, phi, psi, altitude, vx, vy, vz) = _DEMO.unpack_from(
        packet, offset
    )
    major, minor = ctrl_state >> 16, ctrl_state & 0xFFFF
    angles_ok = all(math.isfinite(a) and abs(a) <= ANGLE_LIMIT_MDEG for a in (theta, phi, psi))
    speeds_ok = all(math.isfinite(v) and abs(v) <= SPEED_LIMIT_MMPS for v in (vx, vy, vz))
    if not (
        angles_ok
        and speeds_ok
        and abs(altitude) <= ALTITUDE_LIMIT_MM
        and battery <= BATTERY_LIMIT_PCT
        and major <= max(ControlState)
    ):
        return Rejection.BAD_VALUE
    return DemoData(
        control_state=major,
        control_minor=minor,
        battery_pct=battery,
        roll_rad=math.radians(phi / 1000.0),
        pitch_rad=math.radians(theta / 1000.0),
        yaw_rad=wrap_angle_rad(-math.radians(psi / 1000.0)),
        altitude_m=altitude / 1000.0,
        vx_body_mps=vx / 1000.0,
        vy_body_mps=-vy / 1000.0 + 0.0,
        vz_mps=-vz / 1000.0 + 0.0,
    )


def parse_navdata(packet: bytes) -> Navdata | Rejection:
    """One packet's content, or why it must be discarded (pure; never raises on bad data).

    The sequence rule needs history and is `NavdataDecoder`'s job.
    """
    if len(packet) > NAVDATA_MAX_BYTES:
        return Rejection.TOO_LONG
    if len(packet) < _HEADER.size:
        magic_so_far = any(
            magic.to_bytes(4, "little").startswith(packet[:4])
            for magic in (NAVDATA_MAGIC, NAVDATA_MAGIC_ALT)
        )
        return Rejection.TRUNCATED if magic_so_far else Rejection.BAD_MAGIC
    magic, state, sequence, vision_flag = _HEADER.unpack_from(packet)
    if magic not in (NAVDATA_MAGIC, NAVDATA_MAGIC_ALT):
        return Rejection.BAD_MAGIC
    demo_at: int | None = None
    tags: list[int] = []
    offset = _HEADER.size
    while True:
        if offset + _OPTION_HEADER.size > len(packet):
            return Rejection.TRUNCATED
        tag, size = _OPTION_HEADER.unpack_from(packet, offset)
        if size < _OPTION_HEADER.size or offset + size > len(packet):
            return Rejection.BAD_OPTION_SIZE
        if tag == TAG_CHECKSUM:
            if size != _CHECKSUM_OPTION_BYTES or offset + size != len(packet):
                return Rejection.BAD_OPTION_SIZE
            break
        if tag == TAG_DEMO:
            if size < _DEMO.size or demo_at is not None:
                return Rejection.BAD_OPTION_SIZE
            demo_at = offset
        tags.append(tag)
        offset += size
    (_, _, checksum) = _CHECKSUM.unpack_from(packet, offset)
    if checksum != sum(packet[:offset]) & 0xFFFFFFFF:
        return Rejection.BAD_CHECKSUM
    # Values are judged only once the checksum says they are what the drone sent.
    demo = None if demo_at is None else _decode_demo(packet, demo_at)
    if isinstance(demo, Rejection):
        return demo
    return Navdata(DroneState(state), sequence, vision_flag, demo, tuple(tags))


@dataclass(slots=True)
class NavdataDecoder:
    """Decodes the stream of one drone, applying the sequence rule; counts every packet.

    Sequence rule (the SDK's, plus one for a restarted drone): a packet is accepted when its
    sequence is above the last accepted one. A packet with the com-watchdog bit set resets
    the expectation to its own sequence (the SDK's client does the same), as does one that is
    `SEQUENCE_REORDER_WINDOW` or more behind (the drone restarted). Call `resync()` after a
    receive timeout. Only packets that passed every other check move the expectation.
    """

    last_sequence: int | None = None
    counters: NavdataCounters = field(default_factory=NavdataCounters)

    def resync(self) -> None:
        self.last_sequence = None

    def decode(self, packet: bytes) -> Navdata | None:
        """The packet's content, or None when it was discarded (and counted)."""
        parsed = parse_navdata(packet)
        if isinstance(parsed, Navdata) and not self._in_sequence(parsed):
            parsed = Rejection.STALE_SEQUENCE
        if isinstance(parsed, Rejection):
            setattr(self.counters, parsed.value, getattr(self.counters, parsed.value) + 1)
            return None
        self.counters.accepted += 1
        return parsed

    def _in_sequence(self, navdata: Navdata) -> bool:
        last = self.last_sequence
        resync = (
            last is None
            or navdata.state & DroneState.COM_WATCHDOG
            or navdata.sequence <= last - SEQUENCE_REORDER_WINDOW
        )
        if resync or (last is not None and navdata.sequence > last):
            self.last_sequence = navdata.sequence
            return True
        return False


# --- encoding (the emulator's side) -----------------------------------------------------------


def _wire_float(value: float, what: str) -> float:
    if not math.isfinite(value):
        raise InputError(f"navdata demo {what} {value!r} is not finite")
    return value


def _demo_option(demo: DemoData) -> bytes:
    major = int(demo.control_state)
    if not 0 <= major <= max(ControlState) or not 0 <= demo.control_minor <= 0xFFFF:
        raise InputError(f"navdata demo control state {major}/{demo.control_minor} is invalid")
    if not 0 <= demo.battery_pct <= BATTERY_LIMIT_PCT:
        raise InputError(f"navdata demo battery {demo.battery_pct}% is outside [0, 100]")
    head = _DEMO.pack(
        TAG_DEMO,
        DEMO_OPTION_BYTES,
        (major << 16) | demo.control_minor,
        demo.battery_pct,
        math.degrees(_wire_float(demo.pitch_rad, "pitch_rad")) * 1000.0,
        math.degrees(_wire_float(demo.roll_rad, "roll_rad")) * 1000.0,
        -math.degrees(_wire_float(demo.yaw_rad, "yaw_rad")) * 1000.0 + 0.0,
        round(_wire_float(demo.altitude_m, "altitude_m") * 1000.0),
        _wire_float(demo.vx_body_mps, "vx_body_mps") * 1000.0,
        -_wire_float(demo.vy_body_mps, "vy_body_mps") * 1000.0 + 0.0,
        -_wire_float(demo.vz_mps, "vz_mps") * 1000.0 + 0.0,
    )
    return head + bytes(DEMO_OPTION_BYTES - len(head))  # frame index and deprecated fields


def encode_navdata(
    state: DroneState, sequence: int, *, demo: DemoData | None = None, vision_flag: int = 0
) -> bytes:
    """A navdata packet: header, the demo option when given, then the checksum option.

    Without `demo` this is a bootstrap packet (24 bytes; set `NAVDATA_BOOTSTRAP` in `state`).
    Raises `InputError` for a non-finite or out-of-range value, so the emulator never serves
    a packet a drone could not have sent.
    """
    if not 0 <= sequence <= 0xFFFFFFFF:
        raise InputError(f"navdata sequence {sequence} does not fit 32 bits")
    body = _HEADER.pack(NAVDATA_MAGIC, int(state), sequence, vision_flag)
    if demo is not None:
        body += _demo_option(demo)
    return body + _CHECKSUM.pack(TAG_CHECKSUM, _CHECKSUM_OPTION_BYTES, sum(body) & 0xFFFFFFFF)


# --- the CONFIG acknowledgement exchange ------------------------------------------------------


def demo_mode_configs() -> list[Config]:
    """The CONFIGs that take the drone out of bootstrap into demo mode with the demo option."""
    return [
        config("general:navdata_demo", True),
        config("general:navdata_options", DEMO_OPTIONS_MASK),
    ]


def command_ack_after(ack: bool, command: AtCommand) -> bool:
    """The drone's command-ACK state bit after it accepted `command` (the emulator's rule):
    a CONFIG sets it, CTRL 5 clears it, anything else leaves it."""
    if isinstance(command, Config):
        return True
    if isinstance(command, Ctrl) and command.mode == ControlMode.ACK:
        return False
    return ack


class _Phase(enum.Enum):
    IDLE = "idle"
    AWAIT_ACK = "await_ack"  # CONFIG sent, waiting for the ACK bit
    AWAIT_CLEAR = "await_clear"  # CTRL 5 sent, waiting for the bit to clear


@dataclass(slots=True)
class ConfigHandshake:
    """Sends queued CONFIGs one at a time, as the SDK and the npm client do.

    For each: (clear a stale ACK bit with CTRL 5 first), send the CONFIG (after the
    CONFIG_IDS `ids` when a multiconfig session is open), wait for the ACK state bit, send
    CTRL 5 every `ctrl_resend_s` until the bit clears, then take the next one. A CONFIG not
    acknowledged within `ack_timeout_s` is sent again, up to `attempts` times in all, then
    moved to `failed`. Time comes in as `now_s`; call `poll` with every navdata state.
    """

    ids: ConfigIds | None = None
    ack_timeout_s: float = 0.5
    ctrl_resend_s: float = 0.05
    attempts: int = 3
    pending: deque[Config] = field(default_factory=deque)
    acknowledged: list[Config] = field(default_factory=list)
    failed: list[Config] = field(default_factory=list)
    _phase: _Phase = field(default=_Phase.IDLE, init=False, repr=False)
    _tries: int = field(default=0, init=False, repr=False)
    _sent_s: float = field(default=-math.inf, init=False, repr=False)

    def submit(self, *configs: Config) -> None:
        self.pending.extend(configs)

    @property
    def idle(self) -> bool:
        """Nothing queued and nothing in flight."""
        return self._phase is _Phase.IDLE and not self.pending

    def poll(self, state: DroneState, now_s: float) -> list[AtCommand]:
        """The commands to send now, given the latest navdata state."""
        ack = bool(state & DroneState.COMMAND_ACK)
        match self._phase:
            case _Phase.AWAIT_ACK if ack:
                return self._send_ctrl(now_s)
            case _Phase.AWAIT_ACK if now_s - self._sent_s < self.ack_timeout_s:
                return []
            case _Phase.AWAIT_ACK:
                if self._tries < self.attempts:
                    return self._send_config(now_s)
                self.failed.append(self.pending.popleft())
                self._phase = _Phase.IDLE
                return []
            case _Phase.AWAIT_CLEAR if not ack:
                self.acknowledged.append(self.pending.popleft())
                self._phase = _Phase.IDLE
                return []
            case _Phase.AWAIT_CLEAR:
                return self._send_ctrl(now_s) if now_s - self._sent_s >= self.ctrl_resend_s else []
            case _:
                if not self.pending:
                    return []
                if ack:  # left over from another exchange: clear it before a new CONFIG
                    if now_s - self._sent_s < self.ctrl_resend_s:
                        return []
                    self._sent_s = now_s
                    return [Ctrl(ControlMode.ACK)]
                self._tries = 0
                return self._send_config(now_s)

    def _send_config(self, now_s: float) -> list[AtCommand]:
        self._phase = _Phase.AWAIT_ACK
        self._tries += 1
        self._sent_s = now_s
        head: list[AtCommand] = [] if self.ids is None else [self.ids]
        return [*head, self.pending[0]]

    def _send_ctrl(self, now_s: float) -> list[AtCommand]:
        self._phase = _Phase.AWAIT_CLEAR
        self._sent_s = now_s
        return [Ctrl(ControlMode.ACK)]
