"""The autopilot telemetry a ground station meets, in real pymavlink frames from the in-process
vehicle (lockstep): AUTOPILOT_VERSION, HOME_POSITION, LOCAL_POSITION_NED, ATTITUDE_QUATERNION,
ODOMETRY, DISTANCE_SENSOR, the SYS_STATUS health bits, PING, and their stream rates."""

from __future__ import annotations

import importlib.metadata
import math
from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.mavlink.telemetry_messages import (
    FORWARD_SENSOR_ID,
    flight_sw_version,
    global_from_ned,
    ned_to_body,
    quaternion_ned,
)
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import InProcessGcs, make_drone

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
ORIGIN = (473_977_420, 85_455_940, 488_000)  # lat e7, lon e7, alt mm
VISION_RATE_HZ = 30.0


def _vehicle(write_scenario: ScenarioWriter, autopilot: str) -> InProcessGcs:
    return InProcessGcs(make_drone(write_scenario(), seed=2), autopilot=autopilot)


def _truth_ned(gcs: InProcessGcs) -> tuple[float, float, float]:
    pose = gcs.sim.pose
    return pose.x_m, -pose.y_m, -pose.z_m


def fly_vision(gcs: InProcessGcs, seconds: float,
               each_tick: Callable[[], None] | None = None) -> None:
    """Send the true pose as vision fixes (a perfect tile fix) at 30 Hz, with a heartbeat
    (and `each_tick`: what else the ground station sends at that rate)."""
    for _ in range(round(seconds * VISION_RATE_HZ)):
        pose = gcs.sim.pose
        gcs.heartbeat()
        if each_tick is not None:
            each_tick()
        gcs.send(gcs.mav.vision_position_estimate_encode(
            round(gcs.sim.time_s * 1e6), *_truth_ned(gcs), pose.roll_rad, pose.pitch_rad,
            -pose.yaw_rad))
        gcs.advance(1.0 / VISION_RATE_HZ)


def _request(gcs: InProcessGcs, msg_id: int) -> list[Any]:
    """REQUEST_MESSAGE: ACCEPTED, and what came with it."""
    before = len(gcs.received)
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id) == ACCEPTED
    return [m for _, m in gcs.received[before:] if m.get_msgId() == msg_id]


def _rate_hz(gcs: InProcessGcs, kind: str, since_s: float) -> float:
    times = [t for t, _ in gcs.of_type(kind, since_s)]
    return (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 else 0.0


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_autopilot_version_on_both_requests_with_honest_capabilities(
    write_scenario: ScenarioWriter, autopilot: str
) -> None:
    gcs = _vehicle(write_scenario, autopilot)
    (version,) = _request(gcs, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    before = len(gcs.received)
    assert gcs.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1) == ACCEPTED
    assert [m.get_type() for _, m in gcs.received[before:]] == ["COMMAND_ACK",
                                                                "AUTOPILOT_VERSION"]
    caps = version.capabilities
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    for absent in (mavlink.MAV_PROTOCOL_CAPABILITY_FTP, mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                   mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT):
        assert not caps & absent  # not served: not claimed
    bytewise = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    cast = mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert (caps & bytewise, caps & cast) == ((bytewise, 0) if autopilot == "px4" else (0, cast))
    ours = importlib.metadata.version("groundstation")
    assert version.flight_sw_version == flight_sw_version(ours)
    major, minor, patch = (int(v) for v in ours.split(".")[:3])
    assert version.flight_sw_version >> 8 == major << 16 | minor << 8 | patch


def test_flight_sw_version_layout() -> None:
    assert flight_sw_version("4.5.7") == 4 << 24 | 5 << 16 | 7 << 8 | 255
    assert flight_sw_version("0.1.0.dev3") & 0xFF == mavlink.FIRMWARE_VERSION_TYPE_DEV


def test_no_position_no_home_until_vision_then_both(write_scenario: ScenarioWriter) -> None:
    gcs = _vehicle(write_scenario, "px4")
    gcs.advance(2.0)
    assert gcs.of_type("LOCAL_POSITION_NED") == [] and gcs.of_type("ODOMETRY") == []
    assert _request(gcs, mavlink.MAVLINK_MSG_ID_HOME_POSITION) == []  # accepted, nothing yet
    assert gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION) == mavlink.MAV_RESULT_FAILED
    _, status = gcs.of_type("SYS_STATUS")[-1]
    vision = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert status.onboard_control_sensors_present & vision
    assert not status.onboard_control_sensors_health & vision
    armable = bool(status.onboard_control_sensors_health & prearm)
    assert armable == (gcs.vehicle.prearm_failures() == [])
    start = gcs.sim.time_s
    fly_vision(gcs, 3.0)
    _, status = gcs.of_type("SYS_STATUS")[-1]
    assert status.onboard_control_sensors_health & (vision | prearm) == vision | prearm
    assert 29.0 <= _rate_hz(gcs, "LOCAL_POSITION_NED", start + 1.0) <= 31.0
    t, local = gcs.of_type("LOCAL_POSITION_NED")[-1]
    assert local.time_boot_ms == round(t * 1000)
    assert math.dist((local.x, local.y, local.z), _truth_ned(gcs)) < 0.05
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    (home,) = _request(gcs, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert math.dist((home.x, home.y, home.z), _truth_ned(gcs)) < 0.05
    fly_vision(gcs, 4.5)
    assert len(gcs.of_type("HOME_POSITION", gcs.sim.time_s - 4.0)) == 2  # PX4 streams it
    assert gcs.of_type("GLOBAL_POSITION_INT") == []  # no EKF origin: not on the globe


def test_ardupilot_home_carries_the_ekf_origin(write_scenario: ScenarioWriter) -> None:
    gcs = _vehicle(write_scenario, "ardupilot")
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, *ORIGIN))
    fly_vision(gcs, 2.0)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert gcs.of_type("HOME_POSITION") == []  # ArduPilot sends it on request
    before = len(gcs.received)
    assert gcs.command(mavlink.MAV_CMD_GET_HOME_POSITION) == ACCEPTED
    (home,) = [m for _, m in gcs.received[before:] if m.get_type() == "HOME_POSITION"]
    assert (home.latitude, home.longitude, home.altitude) == global_from_ned(
        ORIGIN, (home.x, home.y, home.z))
    assert abs(home.latitude - ORIGIN[0]) < 100 and abs(home.altitude - ORIGIN[2]) < 100
    local = dict(gcs.of_type("LOCAL_POSITION_NED"))
    t, glob = gcs.of_type("GLOBAL_POSITION_INT")[-1]
    assert 9.0 <= _rate_hz(gcs, "GLOBAL_POSITION_INT", 1.0) <= 11.0
    p = local[t]
    assert (glob.lat, glob.lon, glob.alt) == global_from_ned(ORIGIN, (p.x, p.y, p.z))
    assert (glob.vx, glob.vy, glob.vz) == tuple(round(v * 100) for v in (p.vx, p.vy, p.vz))
    assert abs(glob.relative_alt) <= 10  # on the floor, where it was armed


def _euler_of(q: list[float]) -> tuple[float, float, float]:
    w, x, y, z = q
    return (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def test_quaternion_and_odometry_agree_with_attitude_and_local_position(
    write_scenario: ScenarioWriter,
) -> None:
    gcs = _vehicle(write_scenario, "px4")
    fly_vision(gcs, 1.0)
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 1.0) == ACCEPTED
    for _ in range(round(4 * VISION_RATE_HZ)):  # climb, then a forward-left stick
        fly_vision(gcs, 1.0 / VISION_RATE_HZ)
        gcs.stick(x=300, y=-200, z=500, r=100)
    attitude = dict(gcs.of_type("ATTITUDE"))
    checked = 0
    for t, q in gcs.of_type("ATTITUDE_QUATERNION", 3.0):
        if t in attitude:
            a = attitude[t]
            euler = _euler_of([q.q1, q.q2, q.q3, q.q4])
            assert max(abs(e - v) for e, v in zip(euler, (a.roll, a.pitch, a.yaw),
                                                       strict=True)) < 1e-5
            checked += 1
    assert checked >= 20
    local = dict(gcs.of_type("LOCAL_POSITION_NED"))
    (t, odo) = next((t, m) for t, m in reversed(gcs.of_type("ODOMETRY")) if t in local)
    p = local[t]
    assert (odo.x, odo.y, odo.z) == pytest.approx((p.x, p.y, p.z), abs=1e-6)
    assert (odo.frame_id, odo.child_frame_id) == (mavlink.MAV_FRAME_LOCAL_NED,
                                                  mavlink.MAV_FRAME_BODY_FRD)
    v_body = ned_to_body(list(odo.q), (p.vx, p.vy, p.vz))
    assert (odo.vx, odo.vy, odo.vz) == pytest.approx(v_body, abs=1e-5)
    assert math.isnan(odo.pose_covariance[0])  # unknown


def test_body_rotation_round_trip() -> None:
    q = quaternion_ned(0.1, -0.2, 2.0)
    forward = ned_to_body(q, (math.cos(2.0), math.sin(2.0), 0.0))
    assert forward[0] == pytest.approx(math.cos(0.2), abs=1e-2)  # mostly ahead of the nose


def test_distance_sensors_down_and_forward(write_scenario: ScenarioWriter) -> None:
    gcs = _vehicle(write_scenario, "ardupilot")
    gcs.sim.arm()
    gcs.sim.takeoff(1.0)
    gcs.advance(5.0)
    sensors = gcs.of_type("DISTANCE_SENSOR", 4.0)
    by_id = {sid: [m for _, m in sensors if m.id == sid] for sid in (0, FORWARD_SENSOR_ID)}
    assert 9 <= len(by_id[0]) == len(by_id[FORWARD_SENSOR_ID]) <= 11  # 10 Hz each
    down = by_id[0][-1]
    assert down.orientation == mavlink.MAV_SENSOR_ROTATION_PITCH_270
    assert abs(down.current_distance - gcs.sim.pose.z_m * 100) <= 2
    forward = by_id[FORWARD_SENSOR_ID][-1]
    _, obstacle = gcs.of_type("OBSTACLE_DISTANCE")[-1]
    assert forward.orientation == mavlink.MAV_SENSOR_ROTATION_NONE
    assert forward.current_distance == min(d for d in obstacle.distances if d != 65535)
    assert forward.horizontal_fov == pytest.approx(math.radians(90.0))


def test_message_interval_starts_and_stops_a_new_stream(write_scenario: ScenarioWriter) -> None:
    gcs = _vehicle(write_scenario, "ardupilot")
    q_id = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
    gcs.advance(1.0)
    assert gcs.of_type("ATTITUDE_QUATERNION") == []  # ArduPilot: on request
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, q_id, 100_000) == ACCEPTED
    start = gcs.sim.time_s
    gcs.advance(2.0)
    assert len(gcs.of_type("ATTITUDE_QUATERNION", start)) in (20, 21)
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, q_id, -1) == ACCEPTED
    stop = gcs.sim.time_s
    gcs.advance(1.0)
    assert gcs.of_type("ATTITUDE_QUATERNION", stop + 1e-9) == []


def test_ping_is_answered_to_its_sender(write_scenario: ScenarioWriter) -> None:
    gcs = _vehicle(write_scenario, "px4")
    before = len(gcs.received)
    gcs.send(gcs.mav.ping_encode(123456789, 42, 0, 0))
    gcs.send(gcs.mav.ping_encode(5, 43, 1, 1))  # a reply to a ping of ours: not answered
    (reply,) = [m for _, m in gcs.received[before:] if m.get_type() == "PING"]
    assert (reply.time_usec, reply.seq, reply.target_system, reply.target_component) == (
        123456789, 42, 255, 190)


def test_the_generic_vehicle_keeps_its_old_traffic(write_scenario: ScenarioWriter) -> None:
    gcs = _vehicle(write_scenario, "generic")
    gcs.advance(2.0)
    kinds = {m.get_type() for _, m in gcs.received}
    assert kinds == {"HEARTBEAT", "SYS_STATUS", "ATTITUDE", "OPTICAL_FLOW", "EXTENDED_SYS_STATE",
                     "OBSTACLE_DISTANCE"}
    _, status = gcs.of_type("SYS_STATUS")[-1]
    vision = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    assert not status.onboard_control_sensors_present & vision  # it fuses no fixes
    assert status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert len(_request(gcs, mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR)) == 2  # still on request
