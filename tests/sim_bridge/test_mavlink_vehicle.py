"""The MAVLink vehicle in process and in lockstep: streams, commands, mappings, failsafes."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.drone import VehiclePhase
from sim_bridge.protocols import VideoStream
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import InProcessGcs, make_drone

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
TAKEOFF = mavlink.MAV_CMD_NAV_TAKEOFF
LAND = mavlink.MAV_CMD_NAV_LAND
INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL


def _airborne(gcs: InProcessGcs) -> None:
    assert gcs.command(ARM, 1) == ACCEPTED
    assert gcs.command(TAKEOFF) == ACCEPTED
    for _ in range(50):
        gcs.heartbeat()
        gcs.stick()
        gcs.advance(0.1)
    assert gcs.sim.phase is VehiclePhase.FLYING


def test_default_streams_and_their_rates(write_scenario: ScenarioWriter) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    gcs.advance(5.0)
    counts = {
        kind: len(gcs.of_type(kind))
        for kind in ("HEARTBEAT", "SYS_STATUS", "ATTITUDE", "OPTICAL_FLOW", "OBSTACLE_DISTANCE")
    }
    # Due at t = 0, then every period, up to and including t = 5 s.
    assert counts == {
        "HEARTBEAT": 6,
        "SYS_STATUS": 6,
        "ATTITUDE": 151,
        "OPTICAL_FLOW": 151,
        "OBSTACLE_DISTANCE": 51,
    }
    assert gcs.of_type("VIDEO_STREAM_INFORMATION") == []  # no camera served
    hb = gcs.of_type("HEARTBEAT")[-1][1]
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC)
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    t, att = gcs.of_type("ATTITUDE")[-1]
    assert att.time_boot_ms == round(t * 1000) == 5000
    status = gcs.of_type("SYS_STATUS")[-1][1]
    assert status.battery_remaining == 100 and status.voltage_battery == 12600


def test_set_message_interval_is_honoured(write_scenario: ScenarioWriter) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    att = mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert gcs.command(INTERVAL, att, 100_000) == ACCEPTED  # 10 Hz
    t0 = gcs.clock.now_s()
    gcs.advance(2.0)
    assert len(gcs.of_type("ATTITUDE", since_s=t0)) == 21
    assert gcs.command(INTERVAL, att, -1) == ACCEPTED  # stop
    t1 = gcs.clock.now_s()
    gcs.advance(1.0)
    assert gcs.of_type("ATTITUDE", since_s=t1 + 1e-9) == []
    assert gcs.command(INTERVAL, att, 0) == ACCEPTED  # back to the default 30 Hz
    t2 = gcs.clock.now_s()
    gcs.advance(1.0)
    assert len(gcs.of_type("ATTITUDE", since_s=t2)) == 31
    assert gcs.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att) == ACCEPTED
    reply = gcs.of_type("MESSAGE_INTERVAL")[-1][1]
    assert (reply.message_id, reply.interval_us) == (att, 33333)
    # Not streamed by this vehicle, or a nonsense interval: denied.
    denied = mavlink.MAV_RESULT_DENIED
    assert gcs.command(INTERVAL, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 100_000) == denied
    assert gcs.command(INTERVAL, att, -5) == denied
    assert gcs.command(INTERVAL, math.nan, 100_000) == denied


def test_commands_and_their_results(write_scenario: ScenarioWriter) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    assert gcs.command(TAKEOFF) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4) == mavlink.MAV_RESULT_UNSUPPORTED
    assert gcs.command(ARM, 7) == mavlink.MAV_RESULT_DENIED
    assert gcs.command(ARM, 1) == ACCEPTED
    gcs.advance(1.0)
    hb = gcs.of_type("HEARTBEAT")[-1][1]
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 0.8) == ACCEPTED  # param7: height
    assert gcs.command(INTERVAL, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 100_000) == ACCEPTED
    gcs.advance(0.5)
    assert gcs.of_type("EXTENDED_SYS_STATE")[-1][1].landed_state == (
        mavlink.MAV_LANDED_STATE_TAKEOFF
    )
    gcs.advance(4.0)
    assert gcs.of_type("EXTENDED_SYS_STATE")[-1][1].landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    assert gcs.sim.pose.z_m == pytest.approx(0.8, abs=0.01)
    assert gcs.command(ARM, 0) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # airborne
    assert gcs.command(LAND) == ACCEPTED
    gcs.advance(0.5)
    assert gcs.of_type("EXTENDED_SYS_STATE")[-1][1].landed_state == mavlink.MAV_LANDED_STATE_LANDING
    gcs.advance(4.0)
    assert gcs.of_type("EXTENDED_SYS_STATE")[-1][1].landed_state == (
        mavlink.MAV_LANDED_STATE_ON_GROUND
    )
    assert not gcs.of_type("HEARTBEAT")[-1][1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    counters = gcs.vehicle.counters
    assert counters.accepted == counters.rx_datagrams  # every command was a good datagram


def test_commands_for_another_system_are_not_executed(write_scenario: ScenarioWriter) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    gcs.send(gcs.mav.command_long_encode(7, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0))
    gcs.send(gcs.mav.manual_control_encode(7, 100, 0, 0, 0, 0))
    gcs.send(gcs.mav.manual_control_encode(1, 1001, 0, 0, 0, 0))
    assert not gcs.sim.armed and gcs.of_type("COMMAND_ACK") == []
    assert gcs.vehicle.rx_wrong_target == 2
    assert gcs.vehicle.counters.rx_out_of_range == 1
    gcs.send(gcs.mav.mission_request_list_encode(1, 1))  # no missions: not read
    assert gcs.vehicle.counters.rx_not_whitelisted == 1


def test_stick_axes_and_attitude_map_to_ned(write_scenario: ScenarioWriter) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    _airborne(gcs)
    y0, t0 = gcs.sim.pose.y_m, gcs.clock.now_s()
    for _ in range(20):  # y + = roll right: the drone moves to its right, room -y at yaw 0
        gcs.heartbeat()
        gcs.stick(y=200)
        gcs.advance(0.1)
    flow = gcs.of_type("OPTICAL_FLOW", since_s=t0)[-1][1]
    assert flow.flow_comp_m_y > 0.5 and abs(flow.flow_comp_m_x) < 1e-9  # body right
    assert flow.flow_comp_m_y == pytest.approx(-gcs.sim.state.v_left_mps, abs=0.05)
    assert flow.ground_distance == pytest.approx(1.2, abs=0.01) and flow.quality == 255
    assert gcs.sim.pose.y_m < y0 - 0.5
    assert gcs.sim.pose.roll_rad > 0  # accelerating right: right side down
    t1 = gcs.clock.now_s()
    for _ in range(20):  # r + = clockwise seen from above: room yaw decreases
        gcs.heartbeat()
        gcs.stick(r=100)
        gcs.advance(0.1)
    att = gcs.of_type("ATTITUDE", since_s=t1)[-1][1]
    assert gcs.sim.pose.yaw_rad < -0.4
    assert att.yaw == pytest.approx(-gcs.sim.pose.yaw_rad, abs=1e-6)  # NED: clockwise from north
    assert att.yawspeed == pytest.approx(0.294, rel=0.02)


def test_range_sensor_sectors_run_left_to_right(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario("[sim.range_sensor]\nrange_m = 4.0\n"))
    gcs = InProcessGcs(sim)
    gcs.advance(0.0)
    od = gcs.of_type("OBSTACLE_DISTANCE")[-1][1]
    assert od.frame == mavlink.MAV_FRAME_BODY_FRD
    assert (od.increment, od.increment_f, od.angle_offset) == (5, 5.0, -42.5)
    assert (od.min_distance, od.max_distance) == (5, 400)
    assert od.distances[18:] == [65535] * 54  # elements past the 18 sectors: unused
    # Facing +x from (0.5, 0.5): straight ahead, obstacle 1's face at x = 2.0.
    assert od.distances[8] == od.distances[9] == 150
    # Leftmost sector (42.5 degrees left): obstacle 0's bottom face, about 1.45 m away;
    # rightmost (42.5 degrees right): the y_min wall, about 1.1 m away.
    assert 140 <= od.distances[0] <= 150
    assert 105 <= od.distances[17] <= 115
    sim_without_walls = make_drone(
        write_scenario("[sim.range_sensor]\nrange_m = 4.0\nsees_walls = false\n", name="nowalls")
    )
    gcs = InProcessGcs(sim_without_walls)
    gcs.advance(0.0)
    assert gcs.of_type("OBSTACLE_DISTANCE")[-1][1].distances[17] == 401  # nothing seen


def test_video_stream_is_advertised_and_requestable(write_scenario: ScenarioWriter) -> None:
    video = VideoStream("http://127.0.0.1:8080/stream.mjpg", 30.0, 320, 240, 53.13)
    gcs = InProcessGcs(make_drone(write_scenario()), video=video)
    gcs.advance(0.0)
    info = gcs.of_type("VIDEO_STREAM_INFORMATION")[-1][1]
    assert info.uri == "http://127.0.0.1:8080/stream.mjpg"
    assert (info.resolution_h, info.resolution_v, info.hfov) == (320, 240, 53)
    assert info.flags & mavlink.VIDEO_STREAM_STATUS_FLAGS_RUNNING
    before = len(gcs.of_type("VIDEO_STREAM_INFORMATION"))
    msg_id = mavlink.MAVLINK_MSG_ID_VIDEO_STREAM_INFORMATION
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id) == ACCEPTED
    assert len(gcs.of_type("VIDEO_STREAM_INFORMATION")) == before + 1


def test_stick_silence_over_the_wire_hovers_within_one_second(
    write_scenario: ScenarioWriter,
) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    _airborne(gcs)
    for _ in range(30):
        gcs.heartbeat()
        gcs.stick(x=200)
        gcs.advance(0.1)
    gcs.advance(0.5)  # a 0.5 s cut of both changes nothing (reliability plan R5)
    assert gcs.sim.failsafes == {"stick_lost": 0, "gcs_lost": 0, "battery_low": 0}
    for _ in range(10):
        gcs.heartbeat()
        gcs.stick(x=200)
        gcs.advance(0.1)
    last = gcs.clock.now_s() - 0.1  # the last stick arrived here
    for _ in range(4):
        gcs.heartbeat()
        gcs.advance(0.25)
    assert gcs.sim.watchdog.stick_lost and gcs.sim.failsafes["stick_lost"] == 1
    lost = next(e for e in gcs.sim.events if e.kind == "stick_lost")
    assert last + 1.0 <= lost.t_s <= last + 1.0 + 0.01
    # From then on zero inputs: after the dead time the speed decays with eq. (1)'s lag.
    flows = gcs.of_type("OPTICAL_FLOW", since_s=lost.t_s)
    v0 = flows[0][1].flow_comp_m_x
    gcs.advance(2.0)
    later = [m.flow_comp_m_x for t, m in gcs.of_type("OPTICAL_FLOW") if t > lost.t_s + 2.0]
    assert later[0] < v0 * math.exp(-1.5 / 1.05)
    assert gcs.sim.phase is VehiclePhase.FLYING


def test_heartbeat_silence_over_the_wire_lands_at_five_seconds(
    write_scenario: ScenarioWriter,
) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    _airborne(gcs)
    assert gcs.command(INTERVAL, mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 20_000) == ACCEPTED
    gcs.heartbeat()
    last = gcs.clock.now_s()
    for _ in range(70):  # sticks keep coming, heartbeats do not
        gcs.stick()
        gcs.advance(0.1)
    states = gcs.of_type("EXTENDED_SYS_STATE", since_s=last)
    landing_at = next(t for t, m in states if m.landed_state == mavlink.MAV_LANDED_STATE_LANDING)
    assert last + 5.0 <= landing_at <= last + 5.0 + 0.03
    assert all(
        m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR for t, m in states if t < landing_at
    )
    hb = next(m for t, m in gcs.of_type("HEARTBEAT") if t > landing_at)
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL and hb.custom_mode == 3
