"""AR.Drone 2.0 AT commands (UDP 5556): values, encoder and datagram packing.

The wire format (spec `ardrone-protocol.md` §1): ASCII `AT*NAME=seq[,arg...]` ended by CR;
integers in decimal, strings in double quotes, and floats sent as the signed int32 whose bits
are the IEEE-754 single (`float_to_int32`). Several commands share a datagram of at most
1,024 characters; a command is never split.

Both sides use the same command values:

- the ground station builds them (`pcmd_from_command` is the one place where a body-frame
  `Command` becomes PCMD's roll / pitch / gaz / yaw) and an `AtWriter` numbers and packs them;
  the writer is also where the non-finite policy lives: a PCMD or PCMD_MAG with a NaN or Inf
  argument is sent as a hover PCMD and counted (`nan_dropped`), any other command with a bad
  argument raises `InputError`, so no NaN / Inf bit pattern is ever encoded;
- the emulator's parser (`sim_bridge.ardrone.at_parser.AtParser`) reads them back with the
  firmware's rules (`command_from_pcmd` is the inverse sign mapping).
"""

from __future__ import annotations

import enum
import math
import re
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field

from groundstation.errors import InputError
from groundstation.types import HOVER, Command

AT_MAX_DATAGRAM_CHARS = 1024
"""The firmware rejects a longer datagram in full (spec §1.1)."""

AT_TERMINATOR = b"\r"
INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
SEQUENCE_RESET = 1
"""A command numbered 1 is always accepted and restarts the count (spec §1.3)."""

REF_BASE_BITS = (1 << 18) | (1 << 20) | (1 << 22) | (1 << 24) | (1 << 28)  # 290717696
REF_EMERGENCY_BIT = 1 << 8
REF_TAKEOFF_BIT = 1 << 9

_FLOAT32 = struct.Struct("<f")
_INT32 = struct.Struct("<i")
_FLOAT32_MAX = 3.4028234663852886e38


class PcmdFlag(enum.IntFlag):
    """PCMD's first argument (ardrone_api.h ARDRONE_PROGRESSIVE_CMD_FLAG)."""

    HOVER = 0  # the drone ignores the four values and holds its position
    PROGRESSIVE = 1 << 0
    COMBINED_YAW = 1 << 1
    ABSOLUTE_CONTROL = 1 << 2  # magnetometer mode, with PCMD_MAG's psi


class ControlMode(enum.IntEnum):
    """AT*CTRL modes (ardrone_api.h ARDRONE_CONTROL_MODE)."""

    NONE = 0
    CFG_GET = 4  # the whole config as text on TCP 5559
    ACK = 5  # clears the command-ACK state bit after a CONFIG
    CUSTOM_CFG_GET = 6


class CalibDevice(enum.IntEnum):
    MAGNETOMETER = 0


# --- float <-> int32 --------------------------------------------------------------------------


def float_to_int32(value: float) -> int:
    """The int32 that AT commands write for `value`: its float32 bits read as a signed int.

    Raises `InputError` for NaN, Inf and finite values beyond float32's range (they would be
    sent as an Inf), so no non-finite bit pattern can come out of here. `value` is rounded to
    float32 first; for a float32 value the round trip with `int32_to_float` is exact, -0.0
    and subnormals included.
    """
    if not math.isfinite(value) or abs(value) > _FLOAT32_MAX:
        raise InputError(f"AT float argument {value!r} is not a finite float32")
    try:
        packed = _FLOAT32.pack(value)
    except OverflowError:  # rounds up to Inf in float32
        raise InputError(f"AT float argument {value!r} is not a finite float32") from None
    result: int = _INT32.unpack(packed)[0]
    return result


def int32_to_float(value: int) -> float:
    """The float32 whose bits are `value` (the inverse of `float_to_int32`); may be NaN / Inf."""
    result: float = _FLOAT32.unpack(_INT32.pack(value))[0]
    return result


# --- command values ---------------------------------------------------------------------------

_SAFE_TEXT = re.compile(r"[ !#-~]*")  # printable ASCII without the double quote
_CONFIG_ID = re.compile(r"[0-9A-Fa-f]{8}")


def _check_text(text: str, what: str) -> None:
    if _SAFE_TEXT.fullmatch(text) is None:
        raise InputError(f"{what} {text!r}: only printable ASCII without '\"' can be sent")


@dataclass(frozen=True, slots=True)
class Ref:
    """AT*REF: take off (`takeoff`, a level re-sent every cycle) or land; `emergency` toggles
    the emergency state (cut motors, or reset an emergency). Sent with the base bits 18, 20,
    22, 24, 28 set; read back from bits 8 and 9 only."""

    takeoff: bool = False
    emergency: bool = False


@dataclass(frozen=True, slots=True)
class Pcmd:
    """AT*PCMD: progressive command. Values in [-1, 1] as fractions of the configured limits:
    roll + = bank right, pitch + = nose up (backward), gaz + = climb, yaw + = clockwise."""

    flags: int = PcmdFlag.HOVER
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0

    def values(self) -> tuple[float, ...]:
        return (self.roll, self.pitch, self.gaz, self.yaw)


@dataclass(frozen=True, slots=True)
class PcmdMag:
    """AT*PCMD_MAG: PCMD plus the controller's magnetometer heading `psi` (±1 = ±180°) and its
    accuracy, used only with `PcmdFlag.ABSOLUTE_CONTROL`."""

    flags: int = PcmdFlag.HOVER
    roll: float = 0.0
    pitch: float = 0.0
    gaz: float = 0.0
    yaw: float = 0.0
    psi: float = 0.0
    psi_accuracy: float = 0.0

    def values(self) -> tuple[float, ...]:
        return (self.roll, self.pitch, self.gaz, self.yaw, self.psi, self.psi_accuracy)


@dataclass(frozen=True, slots=True)
class Ftrim:
    """AT*FTRIM: the drone is lying flat (on the ground only)."""


@dataclass(frozen=True, slots=True)
class Calib:
    """AT*CALIB: calibrate a sensor (in flight; the magnetometer makes the drone spin)."""

    device: int = CalibDevice.MAGNETOMETER


@dataclass(frozen=True, slots=True)
class Config:
    """AT*CONFIG: set `key` ("section:name") to `value`, both sent as quoted text. Build it
    with `config()` to get the firmware's text for booleans and numbers."""

    key: str
    value: str

    def __post_init__(self) -> None:
        _check_text(self.key, "CONFIG key")
        _check_text(self.value, f"CONFIG {self.key} value")


@dataclass(frozen=True, slots=True)
class ConfigIds:
    """AT*CONFIG_IDS: the multiconfiguration ids (8 hex digits each) a CONFIG of a non-common
    key must follow while a session is active."""

    session_id: str = "00000000"
    profile_id: str = "00000000"
    application_id: str = "00000000"

    def __post_init__(self) -> None:
        for name in ("session_id", "profile_id", "application_id"):
            value = getattr(self, name)
            if _CONFIG_ID.fullmatch(value) is None:
                raise InputError(f"CONFIG_IDS {name} {value!r}: need 8 hex digits")


@dataclass(frozen=True, slots=True)
class Ctrl:
    """AT*CTRL: control mode; `Ctrl(ControlMode.ACK)` clears the CONFIG ACK state bit."""

    mode: int = ControlMode.NONE
    argument: int = 0


@dataclass(frozen=True, slots=True)
class Comwdg:
    """AT*COMWDG: reset the communication watchdog."""


AtCommand = Ref | Pcmd | PcmdMag | Ftrim | Calib | Config | ConfigIds | Ctrl | Comwdg

HOVER_PCMD = Pcmd()
"""`AT*PCMD=seq,0,0,0,0,0`: the drone holds its position on its own."""

_NAMES: dict[type, str] = {
    Ref: "REF",
    Pcmd: "PCMD",
    PcmdMag: "PCMD_MAG",
    Ftrim: "FTRIM",
    Calib: "CALIB",
    Config: "CONFIG",
    ConfigIds: "CONFIG_IDS",
    Ctrl: "CTRL",
    Comwdg: "COMWDG",
}


def config(key: str, value: str | bool | int | float) -> Config:
    """A CONFIG with the firmware's value text: TRUE / FALSE, decimal integers, floats in
    Python's shortest round-trip decimal ("0.35"; never the int32 trick). A non-finite float
    raises `InputError`."""
    if isinstance(value, bool):
        text = "TRUE" if value else "FALSE"
    elif isinstance(value, int):
        text = str(value)
    elif isinstance(value, float):
        if not math.isfinite(value):
            raise InputError(f"CONFIG {key} value {value!r} is not finite")
        text = repr(value)
    else:
        text = value
    return Config(key, text)


# --- the sign mapping -------------------------------------------------------------------------


def pcmd_from_command(command: Command) -> Pcmd:
    """The PCMD for a body-frame `Command` (x forward, y left, z up, yaw counter-clockwise).

    | Command       | PCMD argument | why                                           |
    | ------------- | ------------- | --------------------------------------------- |
    | forward = +a  | pitch = -a    | pitch negative = nose down = accelerate ahead |
    | left = +a     | roll = -a     | roll positive = bank right                    |
    | up = +a       | gaz = +a      | gaz positive = climb                          |
    | yaw_ccw = +a  | yaw = -a      | yaw positive = clockwise seen from above      |

    HOVER (all four exactly zero) becomes the flag-0 hover PCMD, the drone's own position
    hold; anything else sets `PcmdFlag.PROGRESSIVE`. Values are passed through unclamped, NaN
    included: `AtWriter` clamps to [-1, 1] and sends a non-finite PCMD as a counted hover.
    """
    if command == HOVER:
        return HOVER_PCMD
    # `+ 0.0` turns the -0.0 of a negated zero into 0.0, so the wire shows 0, not -2147483648.
    return Pcmd(
        flags=PcmdFlag.PROGRESSIVE,
        roll=-command.left + 0.0,
        pitch=-command.forward + 0.0,
        gaz=command.up + 0.0,
        yaw=-command.yaw_ccw + 0.0,
    )


def command_from_pcmd(pcmd: Pcmd | PcmdMag) -> Command:
    """The inverse of `pcmd_from_command` (the emulator's view of what it was told to do):
    a PCMD without `PcmdFlag.PROGRESSIVE` is HOVER."""
    if not pcmd.flags & PcmdFlag.PROGRESSIVE:
        return HOVER
    return Command(
        forward=-pcmd.pitch + 0.0,
        left=-pcmd.roll + 0.0,
        up=pcmd.gaz + 0.0,
        yaw_ccw=-pcmd.yaw + 0.0,
    )


# --- encoder ----------------------------------------------------------------------------------


def _clamp_unit(value: float) -> float:
    return min(1.0, max(-1.0, value))


def _check_int32(value: int, what: str) -> str:
    if not INT32_MIN <= value <= INT32_MAX:
        raise InputError(f"{what} {value} does not fit a signed 32-bit integer")
    return str(int(value))


def _arguments(command: AtCommand) -> list[str]:
    match command:
        case Ref(takeoff=takeoff, emergency=emergency):
            bits = REF_BASE_BITS
            bits |= REF_TAKEOFF_BIT if takeoff else 0
            bits |= REF_EMERGENCY_BIT if emergency else 0
            return [str(bits)]
        case Pcmd() | PcmdMag():
            name = _NAMES[type(command)]
            flags = _check_int32(command.flags, f"{name} flags")
            return [flags, *(str(float_to_int32(_clamp_unit(v))) for v in command.values())]
        case Calib(device=device):
            return [_check_int32(device, "CALIB device")]
        case Config(key=key, value=value):
            return [f'"{key}"', f'"{value}"']
        case ConfigIds(session_id=session, profile_id=profile, application_id=application):
            return [f'"{session}"', f'"{profile}"', f'"{application}"']
        case Ctrl(mode=mode, argument=argument):
            return [_check_int32(mode, "CTRL mode"), _check_int32(argument, "CTRL argument")]
        case Ftrim() | Comwdg():
            return []


def encode_command(command: AtCommand, sequence: int) -> bytes:
    """`AT*NAME=sequence[,arg...]` + CR for one command (pure; no policy).

    PCMD values are clamped to [-1, 1] (the drone clamps them too). Raises `InputError` for a
    non-finite float, an integer beyond int32, a sequence outside [0, 2**31 - 1], or a
    command longer than a datagram.
    """
    if not 0 <= sequence <= INT32_MAX:
        raise InputError(f"AT sequence number {sequence} is outside [0, {INT32_MAX}]")
    text = f"AT*{_NAMES[type(command)]}={sequence}"
    arguments = _arguments(command)
    if arguments:
        text += "," + ",".join(arguments)
    encoded = text.encode("ascii") + AT_TERMINATOR
    if len(encoded) > AT_MAX_DATAGRAM_CHARS:
        raise InputError(f"{text[:40]}...: {len(encoded)} characters, over one datagram")
    return encoded


@dataclass(slots=True)
class AtWriterCounters:
    """What an `AtWriter` sent. `nan_dropped` PCMDs went out as a hover instead; `clamped`
    PCMDs had a value outside [-1, 1]. Both are included in `commands`."""

    commands: int = 0
    datagrams: int = 0
    nan_dropped: int = 0
    clamped: int = 0


@dataclass(slots=True)
class AtWriter:
    """Numbers commands and packs them into datagrams (the ground station's sending side).

    The first command is number 1; every command takes the next number (not every
    datagram). `restart()` starts again at 1, which the drone always accepts: call it after
    a reconnect or when navdata shows the com-watchdog bit, as the SDK's client does. The
    number wraps to 1 after 2**31 - 1.
    """

    next_sequence: int = SEQUENCE_RESET
    counters: AtWriterCounters = field(default_factory=AtWriterCounters)

    def restart(self) -> None:
        self.next_sequence = SEQUENCE_RESET

    def pack(self, commands: Iterable[AtCommand]) -> list[bytes]:
        """The datagrams carrying `commands` in order, each at most 1,024 characters.

        A PCMD / PCMD_MAG with a non-finite value is sent as `HOVER_PCMD` (counted in
        `nan_dropped`); any other bad argument raises `InputError` before anything is
        counted or numbered, so a failed call sends nothing and consumes no sequence number.
        """
        encoded: list[bytes] = []
        nan_dropped = clamped = 0
        sequence = self.next_sequence
        for command in commands:
            if isinstance(command, Pcmd | PcmdMag):
                values = command.values()
                if not all(math.isfinite(v) for v in values):
                    command = HOVER_PCMD
                    nan_dropped += 1
                elif any(abs(v) > 1.0 for v in values):
                    clamped += 1
            encoded.append(encode_command(command, sequence))
            sequence = SEQUENCE_RESET if sequence == INT32_MAX else sequence + 1
        datagrams: list[bytes] = []
        current = b""
        for item in encoded:
            if len(current) + len(item) > AT_MAX_DATAGRAM_CHARS:
                datagrams.append(current)
                current = b""
            current += item
        if current:
            datagrams.append(current)
        self.next_sequence = sequence
        self.counters.commands += len(encoded)
        self.counters.datagrams += len(datagrams)
        self.counters.nan_dropped += nan_dropped
        self.counters.clamped += clamped
        return datagrams
