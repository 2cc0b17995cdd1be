"""R2 of the reliability plan: 50,000 seeded bad navdata packets (wrong magic, bad checksum,
option sizes 0 / < 4 / past the end, truncation at every byte, NaN / Inf / 1e30 floats,
sequence going backwards), mixed with good ones. No crash; every bad packet discarded and
counted; the counters add up; no NaN in any decoded value; resync after a restart."""

from __future__ import annotations

import dataclasses
import math
import random
import struct
from collections.abc import Callable

import pytest

from groundstation.link.ardrone.navdata import (
    NAVDATA_MAGIC,
    SEQUENCE_REORDER_WINDOW,
    ControlState,
    DemoData,
    DroneState,
    Navdata,
    NavdataDecoder,
    encode_navdata,
)
from tests.link.ardrone.node_peer import fixture_bytes

SEED = 424242
BAD_PACKETS = 50_000
FLYING = DroneState.FLYING | DroneState.NAVDATA_DEMO
DEMO_AT = 16  # the demo option follows the header
# Offsets of the float fields within the demo option: theta, phi, psi, then vx, vy, vz.
DEMO_FLOAT_OFFSETS = (12, 16, 20, 28, 32, 36)
BAD_FLOATS = (math.nan, math.inf, -math.inf, 1e30, -1e30, 3e38)


def _demo(rng: random.Random) -> DemoData:
    return DemoData(
        control_state=rng.choice(list(ControlState)),
        control_minor=0,
        battery_pct=rng.randint(0, 100),
        roll_rad=rng.uniform(-0.4, 0.4),
        pitch_rad=rng.uniform(-0.4, 0.4),
        yaw_rad=rng.uniform(-3.1, 3.1),
        altitude_m=rng.randint(0, 3000) / 1000,
        vx_body_mps=rng.uniform(-2, 2),
        vy_body_mps=rng.uniform(-2, 2),
        vz_mps=rng.uniform(-1, 1),
    )


def _with_checksum(body: bytes) -> bytes:
    """`body` (a packet without its checksum option) closed with a correct checksum."""
    return body + struct.pack("<HHI", 0xFFFF, 8, sum(body) & 0xFFFFFFFF)


def _set_size(packet: bytes, size: int) -> bytes:
    """The demo option's size field changed (checksum recomputed, so only the size is bad)."""
    body = bytearray(packet[:-8])
    struct.pack_into("<H", body, DEMO_AT + 2, size)
    return _with_checksum(bytes(body))


Corruption = Callable[[random.Random, bytes], bytes]


def wrong_magic(rng: random.Random, packet: bytes) -> bytes:
    magic = rng.choice([0, 0x55667787, 0x88776655, rng.getrandbits(32) | 1 << 33])
    return _with_checksum(struct.pack("<I", magic & 0xFFFFFFFE) + packet[4:-8])


def bad_checksum(rng: random.Random, packet: bytes) -> bytes:
    data = bytearray(packet)
    if rng.random() < 0.5:
        data[rng.randrange(4, len(data) - 8)] ^= 1 << rng.randrange(8)  # body changed
    else:
        struct.pack_into("<I", data, len(data) - 4,
                         (struct.unpack_from("<I", data, len(data) - 4)[0] + rng.randint(1, 255))
                         & 0xFFFFFFFF)
    return bytes(data)


def option_size_zero(rng: random.Random, packet: bytes) -> bytes:
    return _set_size(packet, 0)


def option_size_below_four(rng: random.Random, packet: bytes) -> bytes:
    return _set_size(packet, rng.randint(1, 3))


def option_size_past_the_end(rng: random.Random, packet: bytes) -> bytes:
    return _set_size(packet, rng.randint(len(packet) - DEMO_AT + 1, 0xFFFF))


def truncated(rng: random.Random, packet: bytes) -> bytes:
    return packet[: rng.randrange(len(packet))]


def absurd_float(rng: random.Random, packet: bytes) -> bytes:
    body = bytearray(packet[:-8])
    struct.pack_into("<f", body, DEMO_AT + rng.choice(DEMO_FLOAT_OFFSETS), rng.choice(BAD_FLOATS))
    return _with_checksum(bytes(body))


CORRUPTIONS: list[Corruption] = [
    wrong_magic, bad_checksum, option_size_zero, option_size_below_four,
    option_size_past_the_end, truncated, absurd_float,
]


def _assert_finite(navdata: Navdata) -> None:
    if navdata.demo is not None:
        for item in dataclasses.fields(navdata.demo):
            assert math.isfinite(getattr(navdata.demo, item.name)), item.name


@pytest.mark.realtime
def test_fifty_thousand_bad_packets_all_discarded_and_counted() -> None:
    rng = random.Random(SEED)
    decoder = NavdataDecoder()
    full_mode = fixture_bytes("navdata.bin")  # its demo option is at the same offset
    sequence = 1
    good = 0
    for i in range(BAD_PACKETS):
        sequence += 1
        packet = encode_navdata(FLYING, sequence, demo=_demo(rng))
        last = decoder.last_sequence
        if i % 8 == 7 and last is not None:  # not above the last accepted, otherwise perfect
            late = last - rng.randint(0, min(last - 1, SEQUENCE_REORDER_WINDOW - 1))
            bad = encode_navdata(FLYING, late, demo=_demo(rng))
        else:
            base = full_mode if i % 10 == 3 else packet
            bad = CORRUPTIONS[i % len(CORRUPTIONS)](rng, base)
        assert decoder.decode(bad) is None, f"seed {SEED}, packet {i}: {bad.hex()}"
        if i % 5 == 0:  # good traffic keeps flowing in between
            decoded = decoder.decode(packet)
            assert decoded is not None, f"seed {SEED}, packet {i}"
            _assert_finite(decoded)
            good += 1
    counters = decoder.counters
    assert counters.accepted == good
    assert counters.packets() == BAD_PACKETS + good
    assert min(counters.bad_magic, counters.bad_checksum, counters.bad_option_size,
               counters.truncated, counters.bad_value, counters.stale_sequence) > 0


def test_truncation_at_every_byte() -> None:
    packets = [
        fixture_bytes("navdata.bin"),
        encode_navdata(FLYING, 7, demo=_demo(random.Random(1))),
        encode_navdata(DroneState.NAVDATA_BOOTSTRAP, 1),
    ]
    decoder = NavdataDecoder()
    cuts = 0
    for packet in packets:
        for length in range(len(packet)):
            assert decoder.decode(packet[:length]) is None, f"cut at {length}"
            cuts += 1
        assert decoder.decode(packet) is not None
        decoder.resync()
    assert decoder.counters.packets() - decoder.counters.accepted == cuts


def test_resync_after_a_restarted_drone() -> None:
    decoder = NavdataDecoder()
    assert decoder.decode(encode_navdata(FLYING, 90_000, demo=_demo(random.Random(2))))
    restarted = encode_navdata(DroneState.NAVDATA_BOOTSTRAP, 1)  # no watchdog bit set
    assert decoder.decode(restarted) is not None
    assert decoder.decode(encode_navdata(FLYING, 2, demo=_demo(random.Random(3)))) is not None
    assert decoder.decode(struct.pack("<IIII", NAVDATA_MAGIC, 0, 1, 0)) is None
