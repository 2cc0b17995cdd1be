"""SET_POSITION_TARGET_LOCAL_NED in GUIDED / OFFBOARD: the inner loops track it on the eq. (1)
plant, per type mask and frame, with the autopilots' timeouts (lockstep, pymavlink frames).

The step-response figures in docs/sim_bridge.md ("The autopilot's inner loops") are the ones
`test_a_velocity_step_is_tracked_as_documented` measures; it prints them with `-s`."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.drone import VehiclePhase
from sim_bridge.mavlink.personality import AutopilotPersonality
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import AutopilotGcs, make_drone

POSITION_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)
YAW_RATE_ONLY = (0b111111111 | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE)
STEP_MPS = 0.5


def _flying(write_scenario: ScenarioWriter, autopilot: str = "ardupilot",
            sim: str = "") -> AutopilotGcs:
    """Airborne at 1 m in GUIDED (ArduPilot) or OFFBOARD (PX4), holding."""
    gcs = AutopilotGcs(make_drone(write_scenario(sim)), autopilot)
    if autopilot == "ardupilot":
        gcs.takeoff_ardupilot()
        return gcs
    gcs.takeoff_px4()
    gcs.fly(1.2, setpoint=gcs.velocity(0, 0))
    assert gcs.mode(6) == mavlink.MAV_RESULT_ACCEPTED
    return gcs


def _step_response(record: list[tuple[float, Any]], t0: float) -> tuple[float, float, float]:
    """Rise time 10-90 % (s), overshoot (%), and the mean speed over the last 2 s."""
    v = [(t - t0, s.vx_mps) for t, s in record]
    t10 = next(t for t, x in v if x >= 0.1 * STEP_MPS)
    t90 = next(t for t, x in v if x >= 0.9 * STEP_MPS)
    peak = max(x for _, x in v)
    tail = [x for t, x in v if t > v[-1][0] - 2.0]
    return t90 - t10, 100 * (peak / STEP_MPS - 1), sum(tail) / len(tail)


def test_a_velocity_step_is_tracked_as_documented(write_scenario: ScenarioWriter) -> None:
    for autopilot in ("ardupilot", "px4"):
        gcs = _flying(write_scenario, autopilot)
        record: list[tuple[float, Any]] = []
        t0 = gcs.sim.time_s
        gcs.fly(4.0, setpoint=gcs.velocity(STEP_MPS, 0), record=record, period_s=0.02)
        rise_s, overshoot_pct, steady = _step_response(record, t0)
        print(f"{autopilot}: rise {rise_s:.2f} s, overshoot {overshoot_pct:.1f} %, "
              f"steady {steady:.4f} m/s")
        assert rise_s <= 0.30 and overshoot_pct <= 2.0
        assert abs(steady - STEP_MPS) < 0.01 * STEP_MPS
        assert abs(gcs.sim.state.vy_mps) < 0.005 and abs(gcs.sim.pose.z_m - 1.0) < 0.01


def test_velocity_tracks_against_a_drift(write_scenario: ScenarioWriter) -> None:
    gcs = _flying(write_scenario, sim="[sim.drift]\nenabled = true\nvy_mps = 0.05\n")
    record: list[tuple[float, Any]] = []
    gcs.fly(6.0, setpoint=gcs.velocity(0.3, 0), record=record)
    tail = record[-40:]
    assert abs(sum(s.vx_mps for _, s in tail) / len(tail) - 0.3) < 0.006
    assert abs(sum(s.vy_mps for _, s in tail) / len(tail)) < 0.006


def test_ardupilot_stops_a_velocity_target_after_guid_timeout(
        write_scenario: ScenarioWriter) -> None:
    gcs = _flying(write_scenario)
    gcs.fly(1.0, setpoint=gcs.velocity(0.4, 0))
    gcs.fly(2.9)  # GUID_TIMEOUT = 3 s: still going
    assert abs(gcs.sim.state.vx_mps - 0.4) < 0.01
    gcs.fly(1.5)
    assert abs(gcs.sim.state.vx_mps) < 0.02 and gcs.vehicle.mode_name == "GUIDED"
    gcs.vehicle.parameters.set("GUID_TIMEOUT", 1.0)
    gcs.fly(1.0, setpoint=gcs.velocity(0.4, 0))
    gcs.fly(1.5)
    assert abs(gcs.sim.state.vx_mps) < 0.02


def test_a_position_target_is_reached_and_held(write_scenario: ScenarioWriter) -> None:
    gcs = _flying(write_scenario)
    north, east = gcs.sim.pose.x_m + 0.6, -gcs.sim.pose.y_m - 0.4
    target = gcs.mav.set_position_target_local_ned_encode(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, north, east, -1.3, 0, 0, 0, 0, 0, 0,
        math.radians(30), 0)
    gcs.send(target)
    gcs.fly(8.0)  # sent once: a position target does not time out
    pose = gcs.sim.pose
    assert math.hypot(pose.x_m - north, -pose.y_m - east) < 0.01
    assert abs(pose.z_m - 1.3) < 0.01 and abs(-pose.yaw_rad - math.radians(30)) < 0.01


def test_body_frame_velocity_turns_with_the_heading(write_scenario: ScenarioWriter) -> None:
    gcs = _flying(write_scenario)
    gcs.send(gcs.mav.set_position_target_local_ned_encode(  # face east (yaw 90 deg, NED)
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, POSITION_ONLY, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        math.pi / 2, 0))
    gcs.fly(4.0)
    assert abs(-gcs.sim.pose.yaw_rad - math.pi / 2) < 0.01
    for frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
        gcs.fly(3.0, setpoint=gcs.velocity(0.3, 0, frame=frame))  # forward = east = room -y
        assert abs(gcs.sim.state.vy_mps + 0.3) < 0.01 and abs(gcs.sim.state.vx_mps) < 0.01
    rate = gcs.mav.set_position_target_local_ned_encode(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, YAW_RATE_ONLY, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5)
    gcs.fly(2.0, setpoint=rate)
    attitude = gcs.of_type("ATTITUDE")[-1][1]
    assert abs(attitude.yawspeed - 0.5) < 0.02  # clockwise, as NED says


def test_px4_leaves_offboard_after_com_of_loss_t(write_scenario: ScenarioWriter) -> None:
    gcs = _flying(write_scenario, "px4")
    gcs.vehicle.parameters.set("COM_OF_LOSS_T", 2.5)
    gcs.fly(2.0, setpoint=gcs.velocity(0.3, 0))
    gcs.fly(2.4)
    assert gcs.vehicle.mode_name == "OFFBOARD" and abs(gcs.sim.state.vx_mps - 0.3) < 0.01
    gcs.fly(0.2)
    assert gcs.vehicle.mode_name == "AUTO.LOITER"
    gcs.fly(3.0)
    assert abs(gcs.sim.state.vx_mps) < 0.01  # Hold: stopped


def test_a_setpoint_it_cannot_read_is_refused(write_scenario: ScenarioWriter) -> None:
    gcs = _flying(write_scenario)
    personality = gcs.vehicle.personality
    half_pair = mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE  # y without x
    for frame, mask in ((mavlink.MAV_FRAME_GLOBAL, POSITION_ONLY), (1, half_pair)):
        gcs.send(gcs.mav.set_position_target_local_ned_encode(
            0, 1, 1, frame, mask, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    assert isinstance(personality, AutopilotPersonality)
    assert personality.refused_setpoints == 2
    gcs.send(gcs.mav.set_position_target_local_ned_encode(  # for another vehicle
        0, 2, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    assert gcs.vehicle.rx_wrong_target == 1
    gcs.fly(2.0)
    assert abs(gcs.sim.state.vx_mps) < 0.01 and gcs.sim.phase is VehiclePhase.FLYING
