"""The ArduPilot and PX4 personalities' modes on the wire: HEARTBEAT, mode changes and their
refusals, take-off and landing, sticks per mode, failsafes (lockstep, real pymavlink frames)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.errors import ConfigError
from sim_bridge.drone import VehiclePhase
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import AutopilotGcs, InProcessGcs, make_drone

ACCEPTED, FAILED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_FAILED
REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
ARM, TAKEOFF, LAND = (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF,
                      mavlink.MAV_CMD_NAV_LAND)
STABILIZE, ALT_HOLD, GUIDED, LOITER, LAND_MODE, BRAKE = 0, 2, 4, 5, 9, 17
PX4_POSCTL, PX4_AUTO, PX4_OFFBOARD, PX4_LOITER = 3, 4, 6, 3  # main modes; AUTO sub mode LOITER


def _gcs(write_scenario: ScenarioWriter, autopilot: str) -> AutopilotGcs:
    return AutopilotGcs(make_drone(write_scenario()), autopilot)


def _phase(gcs: AutopilotGcs) -> VehiclePhase:
    return gcs.sim.phase


def test_heartbeats_say_who_the_vehicle_is(write_scenario: ScenarioWriter) -> None:
    ardupilot = _gcs(write_scenario, "ardupilot")
    ardupilot.fly(1.0, fixes=False)
    hb = ardupilot.of_type("HEARTBEAT")[-1][1]
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == STABILIZE
    assert hb.base_mode == (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                            | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                            | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
    assert hb.system_status == mavlink.MAV_STATE_STANDBY
    assert ardupilot.mode_string() == "STABILIZE"

    px4 = _gcs(write_scenario, "px4")
    px4.fly(1.0, fixes=False)
    assert px4.of_type("HEARTBEAT")[-1][1].autopilot == mavlink.MAV_AUTOPILOT_PX4
    # PX4 boots into Position mode, flown as Altitude until it has a position estimate.
    assert px4.mode_string() == "ALTCTL"
    px4.fly(0.5)
    assert px4.mode_string() == "POSCTL"
    assert px4.vehicle.custom_mode == PX4_POSCTL << 16 and px4.vehicle.mode_name == "POSCTL"


def test_ardupilot_position_modes_need_vision_and_the_ekf_origin(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    assert gcs.mode(GUIDED) == FAILED
    assert "Mode GUIDED refused: no vision fix" in gcs.texts()
    gcs.fly(0.5)
    assert gcs.mode(LOITER) == FAILED
    assert "Mode LOITER refused: no EKF origin" in gcs.texts()
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 473977420, 85455940, 488000))
    origin = gcs.of_type("GPS_GLOBAL_ORIGIN")[-1][1]
    assert (origin.latitude, origin.longitude) == (473977420, 85455940)
    assert gcs.mode(GUIDED) == ACCEPTED and gcs.mode_string() == "GUIDED"
    # SET_MODE (the message) is answered as ArduPilot does: COMMAND_ACK of "command" 11.
    gcs.send(gcs.mav.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, BRAKE))
    ack = gcs.of_type("COMMAND_ACK")[-1][1]
    assert (ack.command, ack.result) == (mavlink.MAVLINK_MSG_ID_SET_MODE, ACCEPTED)
    assert gcs.vehicle.mode_name == "BRAKE"
    assert gcs.mode(3) == FAILED  # AUTO: a real mode, not emulated
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 0, LOITER) == mavlink.MAV_RESULT_DENIED


def test_ardupilot_arming_and_take_off_follow_the_mode(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 0, 0, 0))
    gcs.fly(0.5)
    assert gcs.mode(GUIDED) == ACCEPTED
    gcs.fly(1.5, fixes=False)  # the estimate goes stale on the floor: still GUIDED
    assert gcs.vehicle.mode_name == "GUIDED" and not gcs.vehicle.estimate.valid
    assert gcs.vehicle.prearm_failures() == ["VisOdom: not healthy", "Need Position Estimate"]
    assert gcs.command(ARM, 1) == FAILED
    assert "PreArm: Need Position Estimate" in gcs.texts()
    assert gcs.mode(STABILIZE) == ACCEPTED
    assert gcs.command(ARM, 1) == ACCEPTED  # STABILIZE needs no position
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0) == FAILED
    assert "Takeoff refused in STABILIZE" in gcs.texts()
    gcs.fly(0.5)
    assert gcs.mode(GUIDED) == ACCEPTED
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0) == ACCEPTED
    assert gcs.vehicle.home_ned_m is not None
    gcs.fly(6.0)
    assert _phase(gcs) is VehiclePhase.FLYING and abs(gcs.sim.pose.z_m - 1.0) < 0.02
    x0, y0 = gcs.sim.pose.x_m, gcs.sim.pose.y_m
    gcs.fly(5.0)  # GUIDED without setpoints holds where it is
    assert abs(gcs.sim.pose.x_m - x0) < 0.02 and abs(gcs.sim.pose.y_m - y0) < 0.02
    hb = gcs.of_type("HEARTBEAT")[-1][1]
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    assert gcs.mode(LAND_MODE) == ACCEPTED
    gcs.fly(5.0)
    assert _phase(gcs) is VehiclePhase.LANDED and not gcs.sim.armed
    assert gcs.mode_string() == "LAND"


def test_ardupilot_sticks_per_mode(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.takeoff_ardupilot()
    z0, x0 = gcs.sim.pose.z_m, gcs.sim.pose.x_m
    gcs.fly(2.0, sticks=(500, 0, 1000, 0))  # GUIDED: sticks ignored
    assert abs(gcs.sim.pose.z_m - z0) < 0.01 and abs(gcs.sim.pose.x_m - x0) < 0.01
    assert gcs.mode(ALT_HOLD) == ACCEPTED
    gcs.fly(3.0, sticks=(0, 0, 500, 0))  # mid throttle holds the height
    assert abs(gcs.sim.pose.z_m - z0) < 0.01
    rejected = gcs.sim.rejected_sticks
    gcs.fly(1.0, sticks=(300, 0, -1, 0))  # z < 0: the whole packet is dropped
    assert gcs.sim.rejected_sticks == rejected + 20
    assert abs(gcs.sim.state.vx_mps) < 0.01
    gcs.fly(1.0, sticks=(0, 0, 1000, 0))  # full throttle climbs
    assert gcs.sim.pose.z_m > z0 + 0.3
    assert gcs.mode(LOITER) == ACCEPTED
    gcs.fly(4.0, sticks=(500, 0, 500, 0))  # half stick forward: half of STICK_SPEED_MPS
    assert abs(gcs.sim.state.vx_mps - 0.5) < 0.02
    gcs.fly(3.0, sticks=(0, 0, 500, 0))  # centred: it brakes and holds
    x_held = gcs.sim.pose.x_m
    gcs.fly(3.0, sticks=(0, 0, 500, 0))
    assert abs(gcs.sim.pose.x_m - x_held) < 0.01


def test_px4_offboard_needs_a_setpoint_stream(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    gcs.fly(0.5)
    assert gcs.command(ARM, 1) == ACCEPTED
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0) == ACCEPTED
    assert gcs.mode_string() == "TAKEOFF"
    gcs.fly(6.0)
    assert gcs.mode_string() == "LOITER" and gcs.vehicle.mode_name == "AUTO.LOITER"
    assert gcs.mode(PX4_OFFBOARD) == REJECTED
    assert "Mode OFFBOARD refused: setpoints not above 2 Hz" in gcs.texts()
    hold = gcs.velocity(0, 0)
    gcs.fly(3.0, setpoint=hold, period_s=1.0)  # 1 Hz is not a stream
    assert gcs.mode(PX4_OFFBOARD) == REJECTED
    gcs.fly(0.1, setpoint=hold, period_s=0.1)  # one 0.1 s ago: a stream above 2 Hz begins
    assert gcs.mode(PX4_OFFBOARD) == ACCEPTED and gcs.mode_string() == "OFFBOARD"
    gcs.fly(0.9)  # silence shorter than COM_OF_LOSS_T (1 s)
    assert gcs.vehicle.mode_name == "OFFBOARD"
    gcs.fly(0.3)
    assert gcs.vehicle.mode_name == "AUTO.LOITER" and "Offboard setpoints lost" in gcs.texts()
    assert gcs.mode(PX4_POSCTL) == ACCEPTED and gcs.mode(PX4_AUTO, PX4_LOITER) == ACCEPTED
    assert gcs.command(LAND) == ACCEPTED and gcs.vehicle.mode_name == "AUTO.LAND"
    gcs.fly(5.0)
    assert _phase(gcs) is VehiclePhase.LANDED and not gcs.sim.armed


def test_px4_position_loss_in_the_air(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    gcs.takeoff_px4()
    assert gcs.mode(PX4_POSCTL) == ACCEPTED
    gcs.fly(1.5, fixes=False)  # POSCTL without a position is flown as ALTCTL ...
    assert gcs.mode_string() == "ALTCTL" and _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(0.5)  # ... and is Position again with the fixes back
    assert gcs.mode_string() == "POSCTL"
    assert gcs.mode(PX4_AUTO, PX4_LOITER) == ACCEPTED
    gcs.fly(1.5, fixes=False)  # Hold without a position: land
    assert gcs.vehicle.mode_name == "AUTO.LAND" and _phase(gcs) is VehiclePhase.LANDING
    assert "EKF failsafe: position estimate lost" in gcs.texts()
    assert gcs.of_type("HEARTBEAT")[-1][1].system_status == mavlink.MAV_STATE_CRITICAL


def test_ardupilot_gcs_failsafe_follows_its_parameters(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.takeoff_ardupilot()
    gcs.vehicle.parameters.set("FS_GCS_TIMEOUT", 2.0)
    gcs.vehicle.parameters.set("FS_GCS_ENABLE", 0)  # off, the firmware's default
    gcs.fly(4.0, heartbeats=False)
    assert _phase(gcs) is VehiclePhase.FLYING
    gcs.vehicle.parameters.set("FS_GCS_ENABLE", 1)
    gcs.fly(1.0)
    gcs.fly(1.9, heartbeats=False)
    assert _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(0.2, heartbeats=False)
    assert _phase(gcs) is VehiclePhase.LANDING and gcs.vehicle.mode_name == "LAND"
    assert "GCS failsafe: no heartbeat" in gcs.texts()
    assert gcs.sim.failsafes["gcs_lost"] == 1


def test_px4_data_link_failsafe_follows_its_parameters(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    gcs.takeoff_px4()
    gcs.vehicle.parameters.set("NAV_DLL_ACT", 3)  # land
    gcs.vehicle.parameters.set("COM_DL_LOSS_T", 5)
    gcs.fly(4.9, heartbeats=False)
    assert gcs.vehicle.mode_name == "AUTO.LOITER"
    gcs.fly(0.2, heartbeats=False)
    assert gcs.vehicle.mode_name == "AUTO.LAND" and _phase(gcs) is VehiclePhase.LANDING


def test_failing_pre_arm_checks_are_reported_while_disarmed(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.fly(0.5)
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 0, 0, 0))
    assert gcs.mode(GUIDED) == ACCEPTED
    gcs.fly(61.0, fixes=False)
    assert gcs.texts().count("PreArm: Need Position Estimate") == 2


def test_sticks_from_another_system_are_ignored_but_its_commands_are_not(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)  # MAVSDK's default id
    gcs.fly(0.5, sticks=(0, 0, 500, 0))
    assert gcs.vehicle.rx_not_my_gcs == 20  # its sticks and heartbeats, not its fixes
    assert gcs.vehicle.estimate.fixes == 10
    ack = gcs.mav.command_long_encode(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    gcs.send(ack)
    assert gcs.sim.armed
    gcs.vehicle.parameters.set("SYSID_MYGCS", 245)
    gcs.stick(0, 0, 500, 0)
    assert gcs.vehicle.rx_not_my_gcs == 20


def test_the_scenario_chooses_the_personality(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario('[sim.mavlink]\nautopilot = "px4"\n'))
    assert InProcessGcs(sim, autopilot=None).vehicle.autopilot == "px4"
    with pytest.raises(ConfigError, match=r"\[sim.mavlink\] autopilot"):
        make_drone(write_scenario('[sim.mavlink]\nautopilot = "inav"\n'))


def test_px4_takes_off_to_mis_takeoff_alt_without_a_height(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    gcs.vehicle.parameters.set("MIS_TAKEOFF_ALT", 1.6)
    gcs.fly(0.5)
    gcs.command(ARM, 1)
    assert gcs.command(TAKEOFF, 0, 0, 0, 0, 0, 0, float("nan")) == ACCEPTED
    gcs.fly(8.0)
    assert gcs.vehicle.mode_name == "AUTO.LOITER" and abs(gcs.sim.pose.z_m - 1.6) < 0.02


def test_px4_rc_loss_in_a_stick_mode_follows_its_parameters(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    gcs.takeoff_px4()
    gcs.fly(3.0, sticks=(0, 0, 500, 0))  # Hold: sticks ignored, and their silence too
    assert gcs.vehicle.mode_name == "AUTO.LOITER"
    assert gcs.mode(PX4_POSCTL) == ACCEPTED
    gcs.vehicle.parameters.set("NAV_RCL_ACT", 1)  # Hold
    gcs.fly(1.0, sticks=(0, 0, 500, 0))
    gcs.fly(0.45)  # COM_RC_LOSS_T = 0.5 s
    assert gcs.vehicle.mode_name == "POSCTL"
    gcs.fly(0.1)
    assert gcs.vehicle.mode_name == "AUTO.LOITER" and "Manual control lost" in gcs.texts()
    assert gcs.mode(PX4_POSCTL) == ACCEPTED
    gcs.vehicle.parameters.set("NAV_RCL_ACT", 2)  # Return: lands indoors
    gcs.fly(1.0, sticks=(0, 0, 500, 0))
    gcs.fly(1.0)
    assert gcs.vehicle.mode_name == "AUTO.LAND" and _phase(gcs) is VehiclePhase.LANDING


def test_ardupilot_reads_rc_channels_override_as_sticks(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.takeoff_ardupilot()
    assert gcs.mode(LOITER) == ACCEPTED
    z0 = gcs.sim.pose.z_m
    for _ in range(60):  # pitch 1250 us: half stick forward; throttle mid; 0: not overridden
        gcs.send(gcs.mav.rc_channels_override_encode(1, 1, 1500, 1250, 1500, 0, *[0] * 4))
        gcs.fly(0.05)
    assert abs(gcs.sim.state.vx_mps - 0.5) < 0.02 and abs(gcs.sim.pose.z_m - z0) < 0.01


def test_odometry_feeds_the_estimate_as_vision_does(write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    nan = float("nan")
    gcs.send(gcs.mav.odometry_encode(0, mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD,
                                     0.5, -0.5, 0.0, [1, 0, 0, 0], nan, nan, nan, nan, nan, nan,
                                     [nan] * 21, [nan] * 21))
    assert gcs.vehicle.estimate.valid and gcs.vehicle.estimate.position_ned_m[:2] == (0.5, -0.5)
