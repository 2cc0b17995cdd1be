"""The emulator's AT parser: the firmware's rules (sequence numbers, separators, the datagram
limit, malformed, unknown and non-finite commands dropped and counted), and R3 of the
reliability plan: 10,000 malformed AT datagrams never crash it, and it keeps to the sequence
rules and counts every command."""

from __future__ import annotations

import math
import random
import re
import struct

import pytest

from groundstation.link.ardrone import at
from sim_bridge.ardrone.at_parser import AtParser

SEED = 7341
MALFORMED_DATAGRAMS = 10_000


ALL_COMMANDS: list[at.AtCommand] = [
    at.Ref(takeoff=True),
    at.Ref(emergency=True),
    at.Ref(),
    at.Pcmd(at.PcmdFlag.PROGRESSIVE | at.PcmdFlag.COMBINED_YAW, -0.8, 0.5, -1.0, 0.25),
    at.PcmdMag(5, 0.1 + 0.0, -0.75, 0.0, 1.0, 0.5, 0.25),
    at.Ftrim(),
    at.Calib(0),
    at.config("general:navdata_demo", True),
    at.config("leds:leds_anim", "3,1073741824,2"),
    at.ConfigIds("0a1b2c3d", "00000000", "ffffffff"),
    at.Ctrl(at.ControlMode.ACK),
    at.Comwdg(),
]


def _float32(command: at.AtCommand) -> at.AtCommand:
    """The command as the drone holds it: floats rounded to float32."""
    if isinstance(command, at.Pcmd | at.PcmdMag):
        rounded = [at.int32_to_float(at.float_to_int32(v)) for v in command.values()]
        return type(command)(command.flags, *rounded)
    return command


@pytest.mark.parametrize("separator", [b"\r", b"\n", b"\r\n"])
def test_parse_inverts_encode_with_any_separator(separator: bytes) -> None:
    datagram = b"".join(
        at.encode_command(c, i + 1).replace(b"\r", separator) for i, c in enumerate(ALL_COMMANDS)
    )
    parser = AtParser()
    received = parser.feed(datagram)
    assert [r.command for r in received] == [_float32(c) for c in ALL_COMMANDS]
    assert [r.sequence for r in received] == list(range(1, len(ALL_COMMANDS) + 1))
    assert parser.counters.accepted == len(ALL_COMMANDS) == parser.counters.commands()


def test_sequence_rules() -> None:
    parser = AtParser()

    def accepted(*sequences: int) -> list[int]:
        datagram = b"".join(at.encode_command(at.Comwdg(), s) for s in sequences)
        return [r.sequence for r in parser.feed(datagram)]

    assert accepted(0) == [0]  # the npm client's first command
    assert accepted(1, 2, 5) == [1, 2, 5]
    assert accepted(3, 5) == []  # below, and equal to, the last accepted
    assert accepted(6) == [6]
    assert accepted(1, 2) == [1, 2]  # 1 restarts the count
    assert parser.counters.stale_sequence == 2
    nan_bits = struct.unpack("<i", struct.pack("<f", math.nan))[0]
    assert parser.feed(f"AT*PCMD=1,1,{nan_bits},0,0,0\r".encode()) == []  # dropped: no reset
    assert accepted(2, 3) == [3]
    parser.restart()
    assert accepted(40_000) == [40_000]  # a new session starts anywhere


def test_node_style_ref_and_cvdrone_style_ftrim() -> None:
    parser = AtParser()
    received = parser.feed(b"AT*REF=0,512\rAT*REF=1,256\rAT*REF=2,0\rAT*FTRIM=3,\r")
    assert [r.command for r in received] == [
        at.Ref(takeoff=True),
        at.Ref(emergency=True),
        at.Ref(),
        at.Ftrim(),
    ]


def test_too_long_datagram_is_rejected_whole() -> None:
    parser = AtParser()
    head = at.encode_command(at.Ref(takeoff=True), 1)

    def datagram(chars: int) -> bytes:
        filler = chars - len(head) - len(at.encode_command(at.config("k:v", ""), 2))
        return head + at.encode_command(at.config("k:v", "x" * filler), 2)

    assert len(datagram(at.AT_MAX_DATAGRAM_CHARS)) == at.AT_MAX_DATAGRAM_CHARS
    assert len(parser.feed(datagram(at.AT_MAX_DATAGRAM_CHARS))) == 2
    parser.restart()
    assert parser.feed(datagram(at.AT_MAX_DATAGRAM_CHARS + 1)) == []
    assert parser.counters.datagrams_too_long == 1
    assert parser.counters.commands() == 2


def test_malformed_unknown_and_non_finite_are_dropped_and_counted() -> None:
    parser = AtParser()
    nan_bits = struct.unpack("<i", struct.pack("<f", math.nan))[0]
    received = parser.feed(
        b"AT*LED=1,3,1056964608,2\r"  # unknown name: ignored, sequence untouched
        b"AT*PCMD=2,1,0,0\r"  # too few arguments
        b"AT*REF=3,\"512\"\r"  # a string where an integer goes
        b"AT*REF=4,99999999999\r"  # beyond int32
        b"at*ref=5,0\r"  # lower case
        b"AT*REF=6\r"  # missing argument
        b"AT*CONFIG_IDS=7,\"1\",\"2\",\"3\"\r"  # ids that are not 8 hex digits
        + f"AT*PCMD=8,1,{nan_bits},0,0,0\r".encode()
        + b"AT*REF=9,512\r"
        b"AT*REF=10,0"  # no terminator: truncated
    )
    assert [r.command for r in received] == [at.Ref(takeoff=True)]
    c = parser.counters
    assert (c.unknown, c.malformed, c.non_finite, c.accepted) == (1, 7, 1, 1)
    assert c.commands() == 10


def test_parser_clamps_floats_as_the_drone_does() -> None:
    two = at.float_to_int32(2.0)
    received = AtParser().feed(f"AT*PCMD=1,1,{two},{-two},0,0\r".encode())
    assert received[0].command == at.Pcmd(1, 1.0, -1.0, 0.0, 0.0)


# --- 10,000 malformed datagrams into the parser -----------------------------------------------


def _valid_datagram(rng: random.Random, sequence: int) -> bytes:
    commands: list[at.AtCommand] = [
        at.Ref(takeoff=rng.random() < 0.5),
        at.Pcmd(1, rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)),
        at.config("control:altitude_max", rng.randint(500, 5000)),
        at.Ctrl(5),
        at.Ftrim(),
        at.Comwdg(),
    ]
    picked = rng.sample(commands, rng.randint(1, 4))
    return b"".join(at.encode_command(c, sequence + i) for i, c in enumerate(picked))


def _mutate(rng: random.Random, datagram: bytes) -> bytes:
    data = bytearray(datagram)
    kind = rng.randrange(10)
    if kind == 0:  # random bytes
        return rng.randbytes(rng.randint(0, 300))
    if kind == 1:  # truncated anywhere
        return bytes(data[: rng.randrange(len(data) + 1)])
    if kind == 2:  # flipped bits
        for _ in range(rng.randint(1, 4)):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        return bytes(data)
    if kind == 3:  # inserted or deleted bytes
        cut = rng.randrange(len(data) + 1)
        return bytes(data[:cut] + rng.randbytes(rng.randint(0, 5)) + data[cut + 1 :])
    if kind == 4:  # over the datagram limit
        return bytes(data * (at.AT_MAX_DATAGRAM_CHARS // len(data) + 1))
    if kind == 5:  # NaN / Inf bit patterns in a PCMD
        special = rng.choice([math.nan, math.inf, -math.inf])
        bits = struct.unpack("<i", struct.pack("<f", special))[0]
        return f"AT*PCMD={rng.randint(0, 50)},1,{bits},0,0,{bits}\r".encode() + datagram
    if kind == 6:  # separators changed, doubled, removed
        return bytes(data).replace(b"\r", rng.choice([b"\n", b"\r\n", b"\r\r", b"", b"\n\r"]))
    if kind == 7:  # sequence numbers out of range or old
        number = rng.choice([rng.randint(0, 100), 2**31, 2**32 + 5, 10**12])
        return re.sub(rb"=\d+", f"={number}".encode(), bytes(data), count=1)
    if kind == 8:  # arguments of the wrong kind
        return bytes(data).replace(b",", b',"', 1)
    return bytes(data)  # unchanged: keeps valid traffic in the mix


def _pieces(datagram: bytes) -> int:
    normalized = datagram.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    return sum(1 for piece in normalized.split(b"\n") if piece)


@pytest.mark.realtime
def test_malformed_datagrams_never_crash_and_keep_the_sequence_rules() -> None:
    rng = random.Random(SEED)
    parser = AtParser()
    last: int | None = None
    expected_commands = 0
    for i in range(MALFORMED_DATAGRAMS):
        datagram = _mutate(rng, _valid_datagram(rng, 1 + 3 * i))
        if len(datagram) <= at.AT_MAX_DATAGRAM_CHARS:
            expected_commands += _pieces(datagram)
        for received in parser.feed(datagram):
            sequence = received.sequence
            assert last is None or sequence > last or sequence == 1, f"seed {SEED}, #{i}"
            last = sequence
            if isinstance(received.command, at.Pcmd | at.PcmdMag):
                assert all(math.isfinite(v) and abs(v) <= 1 for v in received.command.values())
    counters = parser.counters
    assert counters.datagrams == MALFORMED_DATAGRAMS
    assert counters.commands() == expected_commands
    assert counters.accepted > 1000  # the valid part of the traffic still flows
    assert min(counters.malformed, counters.stale_sequence, counters.non_finite,
               counters.datagrams_too_long, counters.unknown) > 0
