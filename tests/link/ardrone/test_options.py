"""The navdata options the link adds: the firmware's time option, the emulator's range sweep."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.errors import InputError
from groundstation.link.ardrone.navdata import DemoData, DroneState, Navdata, encode_navdata
from groundstation.link.ardrone.navdata import parse_navdata as parse
from groundstation.link.ardrone.options import (
    TAG_RANGE_SWEEP,
    TAG_TIME,
    decode_range_option,
    decode_time_option,
    drone_clock_s,
    encode_range_option,
    encode_time_option,
    option_data,
    with_options,
)
from groundstation.types import FlightState
from tests.link.ardrone.node_peer import run_node

DEMO = DemoData(control_state=3, control_minor=0, battery_pct=64, roll_rad=0.05,
                pitch_rad=-0.1, yaw_rad=1.0, altitude_m=1.2, vx_body_mps=0.3,
                vy_body_mps=-0.2, vz_mps=0.05)
BEARINGS = [math.radians(20 - 10 * i) for i in range(5)]
DISTANCES = [0.9, None, 0.35, None, 1.0]


def sweep_option() -> bytes:
    return encode_range_option(BEARINGS, DISTANCES, sector_width_rad=math.radians(10),
                               min_range_m=0.05, max_range_m=1.0)


def packet_with_options() -> bytes:
    base = encode_navdata(DroneState.FLYING | DroneState.NAVDATA_DEMO, 42, demo=DEMO)
    return with_options(base, encode_time_option(123.456789), sweep_option())


def test_options_ride_in_front_of_a_recomputed_checksum() -> None:
    parsed = parse(packet_with_options())
    assert isinstance(parsed, Navdata)
    assert parsed.option_tags == (0, TAG_TIME, TAG_RANGE_SWEEP)
    assert parsed.demo == parse(encode_navdata(DroneState.FLYING, 42, demo=DEMO)).demo  # type: ignore[union-attr]


def test_the_time_option_keeps_microseconds_modulo_2048_s() -> None:
    data = option_data(packet_with_options(), TAG_TIME)
    assert data is not None and decode_time_option(data) == pytest.approx(123.456789, abs=1e-6)
    wrapped = encode_time_option(2048.0 + 5.25)[4:]
    assert decode_time_option(wrapped) == pytest.approx(5.25) == drone_clock_s(2053.25)
    assert decode_time_option(struct.pack("<I", (3 << 21) | 1_500_000)) is None  # 1.5e6 us
    with pytest.raises(InputError):
        encode_time_option(math.nan)


def test_the_range_sweep_decodes_to_hits_and_clear_sectors() -> None:
    data = option_data(packet_with_options(), TAG_RANGE_SWEEP)
    assert data is not None
    sweep = decode_range_option(data, time_s=7.0)
    assert sweep is not None and sweep.time_s == 7.0
    assert sweep.bearings_rad == pytest.approx(BEARINGS[::2], abs=1e-6)
    assert sweep.distances_m == pytest.approx([0.9, 0.35, 1.0], abs=1e-6)
    assert sweep.clear_bearings_rad == pytest.approx([BEARINGS[1], BEARINGS[3]], abs=1e-6)
    assert sweep.sector_width_rad == pytest.approx(math.radians(10))
    assert (sweep.min_range_m, sweep.max_range_m) == pytest.approx((0.05, 1.0))


@pytest.mark.parametrize("distance", [math.nan, math.inf, 1.5, 0.01])
def test_a_sweep_the_sensor_cannot_have_made_is_refused(distance: float) -> None:
    with pytest.raises(InputError):
        encode_range_option([0.0], [distance], sector_width_rad=0.1, min_range_m=0.05,
                            max_range_m=1.0)
    data = bytearray(encode_range_option([0.0], [0.5], sector_width_rad=0.1, min_range_m=0.05,
                                         max_range_m=1.0)[4:])
    struct.pack_into("<f", data, 20, distance)  # the one sector's distance
    assert decode_range_option(bytes(data), time_s=0.0) is None


@settings(deadline=None)  # the machine is shared: no per-example time limit
@given(st.binary(max_size=80))
def test_garbage_in_a_range_option_is_refused_not_raised(data: bytes) -> None:
    sweep = decode_range_option(data, time_s=0.0)
    if sweep is not None:
        assert all(math.isfinite(v) for v in (*sweep.bearings_rad, *sweep.distances_m))


def test_option_data_finds_nothing_in_a_broken_walk() -> None:
    packet = bytearray(packet_with_options())
    struct.pack_into("<H", packet, 18, 2)  # the demo option's size below its own header
    assert option_data(bytes(packet), TAG_TIME) is None
    assert option_data(packet_with_options(), 0x1234) is None


def test_the_npm_client_reads_packets_with_both_options() -> None:
    """An independent parser walks past the emulator's option and agrees on the rest."""
    (result,) = run_node("navdata.js", stdin=[packet_with_options().hex()])
    assert result["ok"], result
    navdata = result["navdata"]
    assert navdata["sequenceNumber"] == 42 and "time" in navdata["options"]
    assert navdata["demo"]["batteryPercentage"] == 64
    assert navdata["demo"]["altitudeMeters"] == pytest.approx(1.2)
    assert FlightState.FLYING.value in navdata["demo"]["controlState"].lower()
