"""The parameter presets the autopilots boot with, and the vehicle honouring them: the indoor
vision set-up fuses the fixes and lands on a silent ground station (the reliability plan's
R5), the firmware defaults do neither until a user sets them, and a vision source the
parameters do not select is refused as the real EKFs refuse it (lockstep, real frames)."""

from __future__ import annotations

import math
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.config import PARAM_PRESETS
from sim_bridge.drone import VehiclePhase
from sim_bridge.mavlink.parameters import INDOOR, PERSONALITIES, PRESETS, ParameterTable
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import AutopilotGcs, make_drone

ACCEPTED, FAILED = mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_FAILED
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
GUIDED, ALT_HOLD = 4, 2
PX4_OFFBOARD = 6
VISION = mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
FIRMWARE = '[sim.mavlink]\nparams_preset = "firmware"\n'
# What a user sets on a real ArduCopter for vision (docs/link.md), over the firmware defaults.
ARDUPILOT_VISION = {k: v for k, v in INDOOR["ardupilot"].items() if k != "FS_GCS_ENABLE"}


def _gcs(write_scenario: ScenarioWriter, autopilot: str, sim: str = "") -> AutopilotGcs:
    return AutopilotGcs(make_drone(write_scenario(sim)), autopilot)


def _phase(gcs: AutopilotGcs) -> VehiclePhase:
    return gcs.sim.phase  # a call, so that the type checker does not narrow it between steps


def _speed_mps(gcs: AutopilotGcs) -> float:
    return math.hypot(gcs.sim.state.vx_mps, gcs.sim.state.vy_mps)


def _vision_bits(gcs: AutopilotGcs) -> tuple[bool, bool]:
    """SYS_STATUS's VISION_POSITION: (present, healthy), from a fresh SYS_STATUS."""
    gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_SYS_STATUS)
    status = gcs.of_type("SYS_STATUS")[-1][1]
    return (bool(status.onboard_control_sensors_present & VISION),
            bool(status.onboard_control_sensors_health & VISION))


def test_presets_boot_over_the_firmware_defaults(tmp_path: Path) -> None:
    assert set(PRESETS) == set(PARAM_PRESETS)
    for name in PERSONALITIES:
        firmware = ParameterTable.for_autopilot(name)
        indoor = ParameterTable.for_autopilot(name, preset="indoor")
        for spec, value in firmware:
            assert value == spec.default
            assert indoor.get(spec.name) == INDOOR[name].get(spec.name, spec.default)
    ardupilot = ParameterTable.for_autopilot("ardupilot", preset="indoor")
    assert ardupilot.spec("FS_GCS_ENABLE").default == 0  # the spec keeps the firmware's
    assert (ardupilot.get("FS_GCS_ENABLE"), ardupilot.get("VISO_TYPE")) == (5, 1)
    # A params file stores what differs from the boot values, and overrides the preset.
    store = tmp_path / "params.json"
    table = ParameterTable.for_autopilot("px4", store, preset="indoor")
    table.set("NAV_DLL_ACT", 0)
    table.set("COM_DL_LOSS_T", 5)
    again = ParameterTable.for_autopilot("px4", store, preset="indoor")
    assert (again.get("NAV_DLL_ACT"), again.get("COM_DL_LOSS_T")) == (0, 5)
    assert again.get("EKF2_EV_CTRL") == 9


def test_r5_ardupilot_stops_then_lands_when_the_ground_station_falls_silent(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.takeoff_ardupilot()
    gcs.fly(3.0, setpoint=gcs.velocity(0.3, 0.0))
    # The ground station's heartbeats and setpoints stop; vision keeps coming.
    gcs.fly(0.5, heartbeats=False)
    assert gcs.vehicle.mode_name == "GUIDED" and abs(_speed_mps(gcs) - 0.3) < 0.02
    gcs.fly(3.5, heartbeats=False)  # GUID_TIMEOUT (3 s): the velocity target stops it
    assert _speed_mps(gcs) < 0.05 and _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(0.9, heartbeats=False)  # 4.9 s
    assert gcs.vehicle.mode_name == "GUIDED"
    gcs.fly(0.2, heartbeats=False)  # past FS_GCS_TIMEOUT (5 s): FS_GCS_ENABLE = 5, land
    assert gcs.vehicle.mode_name == "LAND" and _phase(gcs) is VehiclePhase.LANDING
    assert "GCS failsafe: no heartbeat" in gcs.texts()


def test_r5_ardupilot_lands_a_manual_flight_on_silence(write_scenario: ScenarioWriter) -> None:
    """The manual interface flies ALT_HOLD, which needs no position: the GCS failsafe is what
    lands it (the stick failsafe has stopped it, zero inputs after 1 s)."""
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.takeoff_ardupilot()
    assert gcs.mode(ALT_HOLD) == ACCEPTED
    gcs.fly(2.0, sticks=(50, 0, 500, 0))  # about 0.3 m/s forward
    gcs.fly(0.5, heartbeats=False, fixes=False)
    assert gcs.vehicle.mode_name == "ALT_HOLD" and _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(2.5, heartbeats=False, fixes=False)
    assert _speed_mps(gcs) < 0.15  # coasting to a stop on eq. (1)'s 1.05 s time constant
    gcs.fly(1.9, heartbeats=False, fixes=False)
    assert _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(0.2, heartbeats=False, fixes=False)
    assert gcs.vehicle.mode_name == "LAND" and "GCS failsafe: no heartbeat" in gcs.texts()


def test_r5_px4_holds_then_lands_when_the_ground_station_falls_silent(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "px4")
    gcs.takeoff_px4()
    forward = gcs.velocity(0.3, 0.0)
    gcs.fly(0.2, setpoint=forward)
    assert gcs.mode(PX4_OFFBOARD) == ACCEPTED
    gcs.fly(3.0, setpoint=forward)
    gcs.fly(0.5, heartbeats=False)
    assert gcs.vehicle.mode_name == "OFFBOARD" and abs(_speed_mps(gcs) - 0.3) < 0.02
    gcs.fly(2.5, heartbeats=False)  # COM_OF_LOSS_T (1 s): Hold
    assert gcs.vehicle.mode_name == "AUTO.LOITER" and _speed_mps(gcs) < 0.05
    gcs.fly(1.9, heartbeats=False)  # 4.9 s
    assert gcs.vehicle.mode_name == "AUTO.LOITER" and _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(0.2, heartbeats=False)  # past COM_DL_LOSS_T (indoor 5 s): NAV_DLL_ACT = 3, land
    assert gcs.vehicle.mode_name == "AUTO.LAND" and _phase(gcs) is VehiclePhase.LANDING
    assert "GCS failsafe: no heartbeat" in gcs.texts()


def test_firmware_defaults_do_not_land_on_silence_but_do_on_vision_loss(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot", FIRMWARE)
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 0, 0, 0))
    gcs.fly(0.5)
    assert gcs.mode(GUIDED) == FAILED and "Mode GUIDED refused: vision not fused" in gcs.texts()
    assert _vision_bits(gcs) == (False, False)
    for name, value in ARDUPILOT_VISION.items():  # as a user would over MAVLink
        gcs.vehicle.parameters.set(name, value)
    gcs.takeoff_ardupilot()
    gcs.fly(8.0, heartbeats=False)  # FS_GCS_ENABLE = 0: flies on
    assert gcs.vehicle.mode_name == "GUIDED" and _phase(gcs) is VehiclePhase.FLYING
    gcs.fly(1.5, heartbeats=False, fixes=False)
    assert gcs.vehicle.mode_name == "LAND" and "EKF failsafe: position estimate lost" in gcs.texts()

    px4 = _gcs(write_scenario, "px4", FIRMWARE)
    assert px4.vehicle.parameters.get("EKF2_EV_CTRL") == 15  # v1.14 fuses vision by default
    px4.takeoff_px4()
    px4.fly(12.0, heartbeats=False)  # NAV_DLL_ACT = 0: holds on
    assert px4.vehicle.mode_name == "AUTO.LOITER" and _phase(px4) is VehiclePhase.FLYING
    px4.fly(1.5, heartbeats=False, fixes=False)
    assert px4.vehicle.mode_name == "AUTO.LAND"


def test_a_vision_source_the_parameters_do_not_select_is_refused(
        write_scenario: ScenarioWriter) -> None:
    gcs = _gcs(write_scenario, "ardupilot")
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, 0, 0, 0))
    gcs.fly(0.5)
    assert _vision_bits(gcs) == (True, True)
    gcs.vehicle.parameters.set("VISO_TYPE", 0)
    gcs.fly(1.5)  # fixes keep coming, unread: the estimate goes stale
    assert gcs.mode(GUIDED) == FAILED and "Mode GUIDED refused: vision not fused" in gcs.texts()
    assert gcs.mode(ALT_HOLD) == ACCEPTED  # a manual mode needs no position
    assert gcs.mode(GUIDED) == FAILED
    assert _vision_bits(gcs) == (False, False)
    gcs.vehicle.parameters.set("VISO_TYPE", 1)
    gcs.vehicle.parameters.set("EK3_SRC1_POSXY", 3)  # GPS, the firmware default
    gcs.fly(0.5)
    assert gcs.mode(GUIDED) == FAILED
    gcs.vehicle.parameters.set("EK3_SRC1_POSXY", 6)
    gcs.fly(0.5)
    assert gcs.mode(GUIDED) == ACCEPTED and _vision_bits(gcs) == (True, True)
    gcs.vehicle.parameters.set("EK3_SRC1_VELZ", 3)  # GPS, the firmware default
    assert gcs.vehicle.prearm_failures() == ["AHRS: EK3 sources require GPS"]
    assert gcs.command(ARM, 1) == FAILED and "PreArm: AHRS: EK3 sources require GPS" in gcs.texts()
    gcs.vehicle.parameters.set("EK3_SRC1_VELZ", 0)
    gcs.vehicle.parameters.set("VISO_TYPE", 0)
    gcs.fly(1.5)
    assert gcs.vehicle.prearm_failures() == ["AHRS: EK3 sources require VisualOdom",
                                             "Need Position Estimate"]

    px4 = _gcs(write_scenario, "px4")
    px4.vehicle.parameters.set("EKF2_EV_CTRL", 8)  # yaw only
    px4.fly(0.5)
    assert not px4.vehicle.estimate.valid and _vision_bits(px4) == (False, False)
    assert px4.mode(4, 3) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # Hold needs a position
