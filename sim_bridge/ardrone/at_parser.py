"""The AR.Drone 2.0 firmware's AT-command parser: received datagrams -> command values.

The emulator's receiving side of `groundstation.link.ardrone.at` (spec `ardrone-protocol.md`
§1): the same command values, read back with the firmware's rules (datagrams over 1,024
characters rejected whole, CR / LF / CRLF separators, malformed and unknown commands ignored
and counted, the sequence rule with its reset at 1).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from groundstation.errors import InputError
from groundstation.link.ardrone import at

_COMMAND_SYNTAX = re.compile(
    r'AT\*([A-Z][A-Z0-9_]*)=(\d{1,10})((?:,(?:-?\d{1,11}|"[ !#-~]*"))*),?'
)
_ARGUMENT = re.compile(r',(-?\d+|"[ !#-~]*")')
_SEPARATOR = re.compile(rb"\r\n|\r|\n")

# Argument kinds per command: i = int32, f = float as int32, s = quoted string.
_SCHEMAS: dict[str, str] = {
    "REF": "i",
    "PCMD": "iffff",
    "PCMD_MAG": "iffffff",
    "FTRIM": "",
    "CALIB": "i",
    "CONFIG": "ss",
    "CONFIG_IDS": "sss",
    "CTRL": "ii",
    "COMWDG": "",
}


@dataclass(frozen=True, slots=True)
class ReceivedCommand:
    """One accepted command and the sequence number it came with."""

    sequence: int
    command: at.AtCommand


@dataclass(slots=True)
class AtParserCounters:
    """What an `AtParser` saw. Every command of a datagram that was not too long ends in
    exactly one of accepted / malformed / unknown / stale_sequence / non_finite, so those five
    add up to the commands received; a too-long datagram is counted once, whole."""

    datagrams: int = 0
    datagrams_too_long: int = 0
    accepted: int = 0
    malformed: int = 0  # bad syntax, wrong arguments, or no terminator
    unknown: int = 0  # well-formed, but a command this drone ignores (LED, ANIM, PMODE, ...)
    stale_sequence: int = 0  # number not above the last accepted one (and not 1)
    non_finite: int = 0  # a float argument whose bits are NaN or Inf

    def commands(self) -> int:
        return self.accepted + self.malformed + self.unknown + self.stale_sequence + self.non_finite


class _DroppedError(Exception):
    """Internal: why one command was dropped (the name of its counter)."""

    def __init__(self, counter: str) -> None:
        super().__init__(counter)
        self.counter = counter


def _decode_arguments(name: str, texts: list[str]) -> tuple[list[int | str], bool]:
    """The typed arguments of a known command, and whether a float argument is non-finite."""
    kinds = _SCHEMAS[name]
    if len(texts) != len(kinds):
        raise _DroppedError("malformed")
    values: list[int | str] = []
    for kind, text in zip(kinds, texts, strict=True):
        is_string = text.startswith('"')
        if is_string != (kind == "s"):
            raise _DroppedError("malformed")
        if is_string:
            values.append(text[1:-1])
            continue
        number = int(text)
        if not at.INT32_MIN <= number <= at.INT32_MAX:
            raise _DroppedError("malformed")
        values.append(number)
    non_finite = any(
        kind == "f" and not math.isfinite(at.int32_to_float(int(value)))
        for kind, value in zip(kinds, values, strict=True)
    )
    return values, non_finite


def _build(name: str, values: list[int | str]) -> at.AtCommand:
    numbers = [v for v in values if isinstance(v, int)]
    texts = [v for v in values if isinstance(v, str)]
    floats = [min(1.0, max(-1.0, at.int32_to_float(v))) for v in numbers[1:]]  # as the drone
    match name:
        case "REF":
            return at.Ref(takeoff=bool(numbers[0] & at.REF_TAKEOFF_BIT),
                       emergency=bool(numbers[0] & at.REF_EMERGENCY_BIT))
        case "PCMD":
            return at.Pcmd(numbers[0], *floats)
        case "PCMD_MAG":
            return at.PcmdMag(numbers[0], *floats)
        case "FTRIM":
            return at.Ftrim()
        case "CALIB":
            return at.Calib(numbers[0])
        case "CONFIG":
            return at.Config(texts[0], texts[1])
        case "CONFIG_IDS":
            return at.ConfigIds(texts[0], texts[1], texts[2])
        case "CTRL":
            return at.Ctrl(numbers[0], numbers[1])
        case _:
            return at.Comwdg()


@dataclass(slots=True)
class AtParser:
    """Parses AT datagrams as the drone's firmware does (the emulator's receiving side).

    - A datagram longer than 1,024 characters is rejected whole.
    - CR, LF and CRLF all end a command; text after the last terminator is a truncated
      command (malformed).
    - A command is accepted when its number is above the last accepted one, or is 1 (a
      restarted client), or is the first of the session, whatever its value (the npm
      `ar-drone` client starts at 0). Anything else is stale and dropped.
    - Malformed commands, unknown names and float arguments that are NaN / Inf are dropped
      and counted. Only accepted commands move the sequence state, so a dropped command
      numbered 1 does not restart the count. Float arguments are clamped to [-1, 1], as the
      drone does.

    `restart()` forgets the session (for a new client, or after the link was declared lost).
    """

    last_sequence: int | None = None
    counters: AtParserCounters = field(default_factory=AtParserCounters)

    def restart(self) -> None:
        self.last_sequence = None

    def feed(self, datagram: bytes) -> list[ReceivedCommand]:
        """The commands of one datagram that the drone would act on, in order."""
        self.counters.datagrams += 1
        if len(datagram) > at.AT_MAX_DATAGRAM_CHARS:
            self.counters.datagrams_too_long += 1
            return []
        pieces = _SEPARATOR.split(datagram)
        unterminated = pieces.pop()  # empty when the datagram ends with a terminator
        accepted: list[ReceivedCommand] = []
        for piece in pieces:
            if piece:
                self._take(piece, accepted)
        if unterminated:
            self.counters.malformed += 1
        return accepted

    def _take(self, piece: bytes, accepted: list[ReceivedCommand]) -> None:
        try:
            accepted.append(self._parse(piece))
        except _DroppedError as dropped:
            setattr(self.counters, dropped.counter, getattr(self.counters, dropped.counter) + 1)
        else:
            self.counters.accepted += 1

    def _parse(self, piece: bytes) -> ReceivedCommand:
        match = _COMMAND_SYNTAX.fullmatch(piece.decode("latin-1"))
        if match is None:
            raise _DroppedError("malformed")
        name, sequence_text, argument_text = match.groups()
        if name not in _SCHEMAS:
            raise _DroppedError("unknown")
        sequence = int(sequence_text)
        if sequence > at.INT32_MAX:
            raise _DroppedError("malformed")
        values, non_finite = _decode_arguments(name, _ARGUMENT.findall(argument_text))
        try:
            command = _build(name, values)
        except InputError:  # e.g. CONFIG_IDS ids that are not 8 hex digits
            raise _DroppedError("malformed") from None
        if non_finite:
            raise _DroppedError("non_finite")
        if not self._sequence_ok(sequence):
            raise _DroppedError("stale_sequence")
        return ReceivedCommand(sequence, command)

    def _sequence_ok(self, sequence: int) -> bool:
        last = self.last_sequence
        if last is None or sequence == at.SEQUENCE_RESET or sequence > last:
            self.last_sequence = sequence
            return True
        return False
