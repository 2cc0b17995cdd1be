"""Malformed datagrams: each is counted under its problem and changes nothing.

The vehicle decodes with the ground station's codec, taking a datagram whole or not at all.
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import CodecCounters, MavlinkCodec, RxFrame
from sim_bridge.mavlink.firmware import HANDLED
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import InProcessGcs, armed, make_drone

GCS = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
REJECTIONS = CodecCounters.REJECTIONS


@dataclass(frozen=True)
class Decoded:
    """The frames of one datagram, or the counter it was rejected under."""

    messages: tuple[RxFrame, ...]
    problem: str | None


def decode_datagram(data: bytes) -> Decoded:
    """One datagram through a codec set up as the vehicle's."""
    codec = MavlinkCodec(whitelist=HANDLED, accept_signed=True, accounting="datagram")
    frames = codec.decode_datagram(data)
    counts = codec.counters.as_dict()
    problem = next((name for name in REJECTIONS if counts[name]), None)
    return Decoded(tuple(frames), problem)


def _arm_frame() -> bytes:
    msg = GCS.command_long_encode(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
    )
    return bytes(msg.pack(GCS))


def _unknown_msgid_frame() -> bytes:
    """A MAVLink 2 frame, CRC and all, of a message id no dialect defines (0xABCDE)."""
    payload = b"\x01\x02\x03"
    header = bytes([0xFD, len(payload), 0, 0, 0, 255, 190, 0xDE, 0xBC, 0x0A])
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(bytes([0]))
    return header + payload + int(crc.crc).to_bytes(2, "little")


def test_a_good_frame_decodes() -> None:
    decoded = decode_datagram(_arm_frame())
    assert decoded.problem is None
    assert [m.msg_type for m in decoded.messages] == ["COMMAND_LONG"]


def test_each_malformation_has_its_counter() -> None:
    good = _arm_frame()
    bad_crc = bytearray(good)
    bad_crc[12] ^= 0x40
    bad_flags = bytearray(good)
    bad_flags[2] = 0x02  # an incompatibility flag this parser does not know
    longer = bytearray(good)
    longer[1] += 5  # the length field promises more than the datagram holds
    shorter = bytearray(good)
    shorter[1] -= 3  # ... or less: the checksum then lands on payload bytes
    cases = {
        b"": "rx_truncated",
        b"hello, drone": "rx_bad_magic",
        bytes(bad_crc): "rx_bad_crc",
        bytes(bad_flags): "rx_bad_incompat",
        bytes(longer): "rx_truncated",
        bytes(shorter): "rx_bad_crc",
        good[:-1]: "rx_truncated",
        good + b"\x00": "rx_bad_magic",  # trailing garbage
        good + b"\xfd": "rx_truncated",  # a second frame that never comes
        b"\x00" + good: "rx_bad_magic",
        _unknown_msgid_frame(): "rx_unknown_msgid",
    }
    for data, counter in cases.items():
        assert decode_datagram(data).problem == counter, data.hex()
    for cut in range(1, len(good)):
        assert decode_datagram(good[:cut]).problem == "rx_truncated"


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_raise(data: bytes) -> None:
    decoded = decode_datagram(data)
    assert decoded.problem in (None, *REJECTIONS)
    assert (decoded.problem is None) == bool(decoded.messages)


def _mutations(rng: random.Random, good: bytes) -> bytes:
    kind = rng.randrange(5)
    if kind == 0:
        return bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
    if kind == 1:
        return good[: rng.randrange(1, len(good))]
    data = bytearray(good)
    if kind == 2:
        data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
    elif kind == 3:
        data[1] = rng.randrange(256)  # a lying length field
    else:
        data[7:10] = rng.randbytes(3)  # a fuzzed message id (the CRC no longer matches)
    return bytes(data)


def test_a_burst_of_garbage_is_counted_and_the_vehicle_carries_on(
    write_scenario: ScenarioWriter,
) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    good = bytes(GCS.manual_control_encode(1, 100, 0, 0, 0, 0).pack(GCS))
    rng = random.Random(5)
    for _ in range(3000):
        gcs.vehicle.receive_datagram(_mutations(rng, good), gcs.ADDRESS)
        gcs.vehicle.receive_datagram(b"\xfd" + rng.randbytes(rng.randrange(0, 40)), gcs.ADDRESS)
    counters = gcs.vehicle.counters
    assert counters.rx_datagrams == 6000
    assert counters.accepted + counters.rejected() == counters.rx_datagrams
    assert counters.rx_truncated > 0 and counters.rx_bad_crc > 0
    assert not armed(gcs.sim)  # no mutation armed the drone
    # The next valid frame is handled as if nothing had happened.
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert armed(gcs.sim)
    gcs.advance(1.0)
    status = gcs.of_type("SYS_STATUS")[-1][1]
    assert status.errors_comm == counters.rejected() % 65536


@pytest.mark.parametrize("axis", ["x", "y", "z", "r"])
def test_an_unused_stick_axis_counts_as_zero(write_scenario: ScenarioWriter, axis: str) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    values = {"x": 300, "y": 300, "z": 300, "r": 300, axis: 32767}
    gcs.stick(**values)
    assert (
        getattr(gcs.sim.stick, {"x": "forward", "y": "left", "z": "up", "r": "yaw_ccw"}[axis]) == 0
    )
