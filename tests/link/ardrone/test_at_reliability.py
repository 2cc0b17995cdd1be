"""R3 of the reliability plan: the AT encoder never sends a NaN / Inf bit pattern, float ⇄ int32
round-trips exactly, and 10,000 malformed AT datagrams never crash the parser, which keeps
to the sequence rules and counts every command."""

from __future__ import annotations

import math
import random
import re
import struct

from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.errors import InputError
from groundstation.link.ardrone.at import (
    AT_MAX_DATAGRAM_CHARS,
    INT32_MAX,
    INT32_MIN,
    AtCommand,
    AtParser,
    AtWriter,
    Comwdg,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdMag,
    Ref,
    config,
    encode_command,
    float_to_int32,
    int32_to_float,
    pcmd_from_command,
)
from groundstation.types import Command

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
FLOAT32 = st.floats(width=32, allow_nan=False, allow_infinity=False, allow_subnormal=True)
SEED = 7341
MALFORMED_DATAGRAMS = 10_000


def _bits(value: float) -> int:
    result: int = struct.unpack("<I", struct.pack("<f", value))[0]
    return result


@given(ANY_FLOAT)
def test_float_to_int32_never_gives_a_non_finite_pattern(value: float) -> None:
    try:
        wire = float_to_int32(value)
    except InputError:
        assert not math.isfinite(value) or abs(value) > 3.4e38
        return
    assert INT32_MIN <= wire <= INT32_MAX
    assert math.isfinite(int32_to_float(wire))


@given(FLOAT32)
def test_float32_round_trip_is_exact(value: float) -> None:
    assert _bits(int32_to_float(float_to_int32(value))) == _bits(value)  # -0.0 and subnormals


@given(st.integers(INT32_MIN, INT32_MAX))
def test_int32_round_trip_is_exact(wire: int) -> None:
    value = int32_to_float(wire)
    if math.isfinite(value):
        assert float_to_int32(value) == wire


PCMD_ARGUMENTS = re.compile(rb"AT\*PCMD(?:_MAG)?=\d+,(-?\d+)((?:,-?\d+)+)\r")


@settings(max_examples=300)
@given(st.lists(st.tuples(st.booleans(), st.lists(ANY_FLOAT, min_size=6, max_size=6)),
                max_size=40))
def test_writer_sends_only_finite_unit_floats(specs: list[tuple[bool, list[float]]]) -> None:
    commands: list[AtCommand] = [
        PcmdMag(5, *values) if mag else Pcmd(1, *values[:4]) for mag, values in specs
    ]
    writer = AtWriter()
    datagrams = writer.pack(commands)
    sent = [m for d in datagrams for m in PCMD_ARGUMENTS.finditer(d)]
    assert len(sent) == len(commands)
    for match in sent:
        for text in match.group(2).split(b",")[1:]:
            value = int32_to_float(int(text))
            assert math.isfinite(value) and -1.0 <= value <= 1.0
    non_finite = sum(
        not all(math.isfinite(v) for v in (values if mag else values[:4])) for mag, values in specs
    )
    assert writer.counters.nan_dropped == non_finite
    assert all(len(d) <= AT_MAX_DATAGRAM_CHARS for d in datagrams)


@given(ANY_FLOAT, ANY_FLOAT, ANY_FLOAT, ANY_FLOAT)
def test_any_command_maps_to_a_sendable_pcmd(forward: float, left: float, up: float,
                                             yaw_ccw: float) -> None:
    writer = AtWriter()
    (datagram,) = writer.pack([pcmd_from_command(Command(forward, left, up, yaw_ccw))])
    (received,) = AtParser().feed(datagram)
    assert isinstance(received.command, Pcmd)
    assert all(math.isfinite(v) for v in received.command.values())
    finite = all(math.isfinite(v) for v in (forward, left, up, yaw_ccw))
    assert writer.counters.nan_dropped == (0 if finite else 1)


# --- 10,000 malformed datagrams into the parser -----------------------------------------------


def _valid_datagram(rng: random.Random, sequence: int) -> bytes:
    commands: list[AtCommand] = [
        Ref(takeoff=rng.random() < 0.5),
        Pcmd(1, rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)),
        config("control:altitude_max", rng.randint(500, 5000)),
        Ctrl(5),
        Ftrim(),
        Comwdg(),
    ]
    picked = rng.sample(commands, rng.randint(1, 4))
    return b"".join(encode_command(c, sequence + i) for i, c in enumerate(picked))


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
        at = rng.randrange(len(data) + 1)
        return bytes(data[:at] + rng.randbytes(rng.randint(0, 5)) + data[at + 1 :])
    if kind == 4:  # over the datagram limit
        return bytes(data * (AT_MAX_DATAGRAM_CHARS // len(data) + 1))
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


def test_malformed_datagrams_never_crash_and_keep_the_sequence_rules() -> None:
    rng = random.Random(SEED)
    parser = AtParser()
    last: int | None = None
    expected_commands = 0
    for i in range(MALFORMED_DATAGRAMS):
        datagram = _mutate(rng, _valid_datagram(rng, 1 + 3 * i))
        if len(datagram) <= AT_MAX_DATAGRAM_CHARS:
            expected_commands += _pieces(datagram)
        for received in parser.feed(datagram):
            sequence = received.sequence
            assert last is None or sequence > last or sequence == 1, f"seed {SEED}, #{i}"
            last = sequence
            if isinstance(received.command, Pcmd | PcmdMag):
                assert all(math.isfinite(v) and abs(v) <= 1 for v in received.command.values())
    counters = parser.counters
    assert counters.datagrams == MALFORMED_DATAGRAMS
    assert counters.commands() == expected_commands
    assert counters.accepted > 1000  # the valid part of the traffic still flows
    assert min(counters.malformed, counters.stale_sequence, counters.non_finite,
               counters.datagrams_too_long, counters.unknown) > 0
