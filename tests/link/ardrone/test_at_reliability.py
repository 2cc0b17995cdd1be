"""R3 of the reliability plan: the AT encoder never sends a NaN / Inf bit pattern and float ⇄
int32 round-trips exactly (the 10,000 malformed datagrams into the emulator's parser:
tests/sim_bridge/test_at_parser.py)."""

from __future__ import annotations

import math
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
    AtWriter,
    Pcmd,
    PcmdMag,
    float_to_int32,
    int32_to_float,
    pcmd_from_command,
)
from groundstation.types import Command
from sim_bridge.ardrone.at_parser import AtParser

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True)
FLOAT32 = st.floats(width=32, allow_nan=False, allow_infinity=False, allow_subnormal=True)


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
