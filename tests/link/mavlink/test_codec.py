"""The MAVLink codec: frames, counters, conventions (NED ⇄ room, MANUAL_CONTROL axes)."""

from __future__ import annotations

import math
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import MavlinkCodec
from groundstation.link.mavlink.telemetry import (
    TelemetryAssembler,
    heading_frame,
    range_reading,
    room_from_ned,
    room_yaw_from_ned_yaw,
)
from groundstation.types import Command, FlightState

VEHICLE = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def frame(message: Any, *, v1: bool = False) -> bytes:
    data = bytes(message.pack(VEHICLE, force_mavlink1=v1))
    VEHICLE.seq = (VEHICLE.seq + 1) % 256
    return data


def attitude(roll: float = 0.1, pitch: float = 0.2, yaw: float = 0.3) -> bytes:
    return frame(VEHICLE.attitude_encode(0, roll, pitch, yaw, 0, 0, 0))


def decoded(data: bytes) -> Any:
    return mavlink.MAVLink(None).decode(bytearray(data))


@pytest.mark.parametrize(("yaw_ned_deg", "yaw_room_deg"), [
    (0, 0), (90, -90), (-90, 90), (180, 180), (45, -45), (-135, 135)])
def test_ned_yaw_to_room_yaw(yaw_ned_deg: float, yaw_room_deg: float) -> None:
    yaw_room = room_yaw_from_ned_yaw(math.radians(yaw_ned_deg))
    assert math.degrees(yaw_room) == pytest.approx(yaw_room_deg)
    assert room_yaw_from_ned_yaw(yaw_room) == pytest.approx(
        math.remainder(math.radians(yaw_ned_deg), math.tau) or 0.0)


def test_ned_vectors_to_room_and_heading_frame() -> None:
    assert room_from_ned(1.0, 2.0, -3.0) == (1.0, -2.0, 3.0)
    # Facing east (room yaw -90 degrees), moving east: straight ahead.
    vx, vy, _ = room_from_ned(0.0, 1.0, 0.0)
    assert heading_frame(vx, vy, math.radians(-90)) == pytest.approx((1.0, 0.0))
    # Facing north, moving west: to the left.
    vx, vy, _ = room_from_ned(0.0, -1.0, 0.0)
    assert heading_frame(vx, vy, 0.0) == pytest.approx((0.0, 1.0))


def test_whitelisted_frames_pass_others_are_counted() -> None:
    codec = MavlinkCodec()
    gps = frame(VEHICLE.gps_raw_int_encode(0, 3, 1, 2, 3, 4, 5, 6, 7, 8))
    got = codec.decode_datagram(attitude() + gps + attitude(yaw=0.5))
    assert [f.msg_type for f in got] == ["ATTITUDE", "ATTITUDE"]
    assert got[1].message.yaw == pytest.approx(0.5)
    assert (got[0].sysid, got[0].compid) == (1, 1)
    c = codec.counters
    assert (c.rx_datagrams, c.rx_frames, c.accepted, c.rx_not_whitelisted) == (1, 3, 2, 1)
    assert c.balanced()


def test_mavlink1_frames_are_read() -> None:
    codec = MavlinkCodec()
    got = codec.decode_datagram(frame(VEHICLE.attitude_encode(0, 0.1, 0, 0, 0, 0, 0), v1=True))
    assert got[0].message.roll == pytest.approx(0.1)


@pytest.mark.parametrize(("data", "counter"), [
    (b"", "rx_truncated"),
    (b"\x00\x01\x02", "rx_bad_magic"),
    (attitude()[:-1], "rx_truncated"),
    (attitude()[:-2] + b"\x00\x00", "rx_bad_crc"),
    (attitude(roll=math.nan), "nan_dropped"),
    (attitude(pitch=math.inf), "nan_dropped"),
    (attitude(roll=10.0), "rx_out_of_range"),
    (frame(VEHICLE.attitude_encode(0, 0.1, 0.2, 0.3, 0, math.nan, 0)), "nan_dropped"),
    (frame(VEHICLE.attitude_encode(0, 0.1, 0.2, 0.3, 0, 0, 1e22)), "rx_out_of_range"),
    (frame(VEHICLE.sys_status_encode(0, 0, 0, 0, 0, 0, 120, 0, 0, 0, 0, 0, 0)),
     "rx_out_of_range"),
])
def test_each_rejection_has_its_counter(data: bytes, counter: str) -> None:
    codec = MavlinkCodec()
    assert codec.decode_datagram(data) == []
    assert getattr(codec.counters, counter) == 1
    assert codec.counters.balanced() and codec.counters.rx_frames == 1


def test_signed_frames_are_rejected_without_signing_and_then_parsing_goes_on() -> None:
    signer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    signer.signing.secret_key = bytes(32)
    signer.signing.sign_outgoing = True
    signed = bytes(signer.attitude_encode(0, 0, 0, 0, 0, 0, 0).pack(signer))
    codec = MavlinkCodec()
    got = codec.decode_datagram(signed + attitude())
    assert len(got) == 1 and codec.counters.rx_bad_sig == 1


def test_a_side_may_read_signed_frames_unverified() -> None:
    signer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    signer.signing.secret_key = bytes(32)
    signer.signing.sign_outgoing = True
    signed = bytes(signer.attitude_encode(0, 0, 0, 0, 0, 0, 0).pack(signer))
    codec = MavlinkCodec(accept_signed=True)
    got = codec.decode_datagram(signed + attitude())
    assert len(got) == 2 and codec.counters.rx_bad_sig == 0 and codec.counters.balanced()


def test_per_datagram_accounting_takes_a_datagram_whole_or_not_at_all() -> None:
    codec = MavlinkCodec(accounting="datagram")
    gps = frame(VEHICLE.gps_raw_int_encode(0, 3, 1, 2, 3, 4, 5, 6, 7, 8))
    assert codec.decode_datagram(attitude() + b"\x00") == []  # counted once, its first problem
    assert len(codec.decode_datagram(attitude() + gps + attitude())) == 2  # gps skipped
    assert codec.decode_datagram(gps) == []  # nothing this side reads
    c = codec.counters
    assert (c.rx_datagrams, c.rx_frames, c.accepted) == (3, 6, 1)
    assert (c.rx_bad_magic, c.rx_not_whitelisted) == (1, 1) and c.balanced()


def test_the_vehicle_side_reads_sticks_within_full_scale() -> None:
    codec = MavlinkCodec(whitelist=frozenset({"MANUAL_CONTROL"}))
    full_scale_and_unused = VEHICLE.manual_control_encode(1, 1000, 32767, -1000, 0, 0)
    assert len(codec.decode_datagram(frame(full_scale_and_unused))) == 1
    assert codec.decode_datagram(frame(VEHICLE.manual_control_encode(1, 1001, 0, 0, 0, 0))) == []
    assert codec.counters.rx_out_of_range == 1


def test_unknown_ids_are_skipped_by_their_length() -> None:
    unknown = bytearray(attitude())
    unknown[7:10] = (0xFFFFF0).to_bytes(3, "little")
    codec = MavlinkCodec()
    got = codec.decode_datagram(bytes(unknown) + attitude())
    assert len(got) == 1 and codec.counters.rx_unknown_msgid == 1


def test_every_valid_frame_is_offered_to_the_log_accepted_or_not() -> None:
    logged: list[bytes] = []
    gps = frame(VEHICLE.gps_raw_int_encode(0, 3, 1, 2, 3, 4, 5, 6, 7, 8))
    data = attitude() + gps + attitude(roll=math.nan)
    MavlinkCodec().decode_datagram(data + b"junk", logged.append)
    assert b"".join(logged) == data


def test_manual_control_axes_and_signs() -> None:
    codec = MavlinkCodec()
    m = decoded(codec.manual_control(Command(forward=0.5, left=0.25, up=-0.4, yaw_ccw=0.1), 7))
    assert (m.target, m.x, m.y, m.z, m.r) == (7, 500, -250, -400, -100)
    assert m.get_srcSystem() == 255
    m = decoded(codec.manual_control(Command(up=0.4), 7, z_mode="throttle"))
    assert m.z == 700


def test_manual_control_never_encodes_nan_and_clamps() -> None:
    codec = MavlinkCodec()
    for bad in (math.nan, math.inf, -math.inf):
        m = decoded(codec.manual_control(Command(forward=0.5, yaw_ccw=bad), 1))
        assert (m.x, m.y, m.z, m.r) == (0, 0, 0, 0)
    m = decoded(codec.manual_control(Command(forward=2.0, left=-7.0), 1))
    assert (m.x, m.y) == (1000, 1000)
    assert (codec.counters.tx_nan_zeroed, codec.counters.tx_clamped) == (3, 1)


def test_command_long_refuses_non_finite_parameters() -> None:
    with pytest.raises(ValueError, match="MAV_CMD_NAV_TAKEOFF"):
        MavlinkCodec().command_long(1, 1, 22, (0, 0, 0, math.nan, 0, 0, 1), 0)


def test_sequence_numbers_count_up() -> None:
    codec = MavlinkCodec()
    seqs = [decoded(codec.heartbeat()).get_seq() for _ in range(3)]
    assert seqs == [0, 1, 2]


def _messages(*data: bytes) -> list[Any]:
    codec = MavlinkCodec()
    return [f.message for d in data for f in codec.decode_datagram(d)]


def test_assembler_merges_and_ages_by_the_oldest_part() -> None:
    att, pos = _messages(attitude(yaw=math.radians(90)),
                         frame(VEHICLE.local_position_ned_encode(0, 0, 0, -1.5, 0.0, 2.0, -0.5)))
    asm = TelemetryAssembler()
    assert asm.update(att, 10.0) is None  # no velocity yet
    sample = asm.update(pos, 10.5)
    assert sample is not None
    assert sample.time_s == 10.0
    assert sample.yaw_rad == pytest.approx(math.radians(-90))
    assert (sample.vx_body_mps, sample.vy_body_mps) == pytest.approx((2.0, 0.0), abs=1e-6)  # ahead
    assert sample.vz_mps == pytest.approx(0.5) and sample.altitude_m == pytest.approx(1.5)
    assert sample.battery_pct is None and not sample.armed
    assert sample.flight_state is FlightState.LANDED


def test_an_attitude_newer_than_the_velocity_is_turned_back_to_the_sample_s_instant() -> None:
    """The sample is stamped with its older part; the newer attitude is turned back along its
    rates to it, so a turning drone's heading matches the stamp."""
    pos = frame(VEHICLE.local_position_ned_encode(0, 0, 0, -1.5, 0.0, 0.0, 0.0))
    turning = frame(VEHICLE.attitude_encode(0, 0.1, 0.2, 0.5, 1.0, -1.0, 3.0))  # 3 rad/s cw
    asm = TelemetryAssembler()
    pos_msg, att_msg = _messages(pos, turning)
    asm.update(pos_msg, 10.0)
    sample = asm.update(att_msg, 10.03)
    assert sample is not None and sample.time_s == 10.0
    assert sample.yaw_rad == pytest.approx(room_yaw_from_ned_yaw(0.5 - 3.0 * 0.03))
    assert (sample.roll_rad, sample.pitch_rad) == pytest.approx((0.1 - 0.03, 0.2 + 0.03))


def test_flight_state_from_landed_state_or_from_armed_and_height() -> None:
    armed = frame(VEHICLE.heartbeat_encode(2, 12, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 0, 4))
    emergency = frame(VEHICLE.heartbeat_encode(2, 12, 0, 0, mavlink.MAV_STATE_EMERGENCY))
    high = frame(VEHICLE.local_position_ned_encode(0, 0, 0, -1.0, 0, 0, 0))
    landing = frame(VEHICLE.extended_sys_state_encode(0, mavlink.MAV_LANDED_STATE_LANDING))
    asm = TelemetryAssembler()
    hb, att, pos, ext, emer = _messages(armed, attitude(), high, landing, emergency)
    asm.update(hb, 0.0)
    asm.update(att, 0.0)
    sample = asm.update(pos, 0.0)
    assert sample is not None and sample.flight_state is FlightState.FLYING and sample.armed
    asm.update(ext, 0.0)
    assert (s := asm.update(att, 0.1)) is not None and s.flight_state is FlightState.LANDING
    asm.update(emer, 0.0)
    assert (s := asm.update(att, 0.2)) is not None and s.flight_state is FlightState.EMERGENCY


def test_obstacle_distance_sectors() -> None:
    # Sectors of 20 degrees from -20 degrees, clockwise: sector i at 20 * i - 20 degrees.
    distances = [65535] * 72
    distances[0] = 250  # 20 degrees to the left
    distances[2] = 501  # max + 1, 20 degrees to the right: nothing seen
    distances[3] = 5  # below min: no reading
    distances[6] = 100  # 100 degrees to the right
    msg = _messages(frame(VEHICLE.obstacle_distance_encode(
        0, 0, distances, 0, 10, 500, 20.0, -20.0, mavlink.MAV_FRAME_BODY_FRD)))[0]
    sweep = range_reading(msg, time_s=1.0, yaw_ned_rad=None)
    assert sweep is not None
    assert sweep.bearings_rad == pytest.approx((math.radians(20), math.radians(-100)))
    assert sweep.distances_m == pytest.approx((2.5, 1.0))
    assert len(sweep.hits()) == 2
    assert sweep.clear_bearings_rad == pytest.approx((math.radians(-20),))
    assert sweep.sector_width_rad == pytest.approx(math.radians(20))
    north = _messages(frame(VEHICLE.obstacle_distance_encode(
        0, 0, distances, 0, 10, 500, 20.0, -20.0, mavlink.MAV_FRAME_LOCAL_NED)))[0]
    assert range_reading(north, time_s=1.0, yaw_ned_rad=None) is None


def test_an_obstacle_sweep_in_an_unknown_frame_is_out_of_range() -> None:
    codec = MavlinkCodec()
    codec.decode_datagram(frame(VEHICLE.obstacle_distance_encode(
        0, 0, [100] * 72, 5, 10, 500, 0.0, 0.0, mavlink.MAV_FRAME_LOCAL_FLU)))
    assert codec.counters.rx_out_of_range == 1


def flow(t_usec: int, forward: float, right: float, distance: float) -> bytes:
    return frame(VEHICLE.optical_flow_encode(t_usec, 0, 0, 0, forward, right, 255, distance))


def test_optical_flow_velocities_and_climb_rate() -> None:
    att, f1, f2, unknown = _messages(attitude(yaw=math.radians(30)),
                                     flow(1_000_000, 0.4, 0.1, 1.00),
                                     flow(1_100_000, 0.4, 0.1, 1.02),
                                     flow(1_200_000, 0.4, 0.1, -1.0))
    asm = TelemetryAssembler()
    asm.update(att, 0.0)
    first = asm.update(f1, 0.01)
    assert first is not None and first.vz_mps == 0.0
    second = asm.update(f2, 0.11)
    assert second is not None
    assert (second.vx_body_mps, second.vy_body_mps) == pytest.approx((0.4, -0.1), abs=1e-6)
    assert second.altitude_m == pytest.approx(1.02, abs=1e-6)
    assert second.vz_mps == pytest.approx(0.2, abs=1e-4)  # 2 cm in 0.1 s
    third = asm.update(unknown, 0.21)  # negative ground_distance: unknown, keep the last
    assert third is not None and third.altitude_m == pytest.approx(1.02, abs=1e-6)


def test_local_position_wins_over_optical_flow_while_fresh() -> None:
    att, pos, fl = _messages(attitude(yaw=0.0),
                             frame(VEHICLE.local_position_ned_encode(0, 0, 0, -2.0, 1.0, 0, 0)),
                             flow(0, 0.3, 0.0, 0.5))
    asm = TelemetryAssembler(position_fresh_s=1.0)
    asm.update(att, 0.0)
    asm.update(pos, 0.0)
    assert asm.update(fl, 0.5) is None  # ignored: the autopilot's estimate is fresh
    late = asm.update(fl, 1.5)
    assert late is not None and late.altitude_m == pytest.approx(0.5)


def test_a_whitelist_beyond_what_the_codec_reads_is_refused() -> None:
    with pytest.raises(ValueError, match="GPS_RAW_INT"):
        MavlinkCodec(whitelist=frozenset({"ATTITUDE", "GPS_RAW_INT"}))
