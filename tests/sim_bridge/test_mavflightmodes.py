"""pymavlink's own `mavflightmodes.py` reads a tlog of a flight of each personality and names
its modes as the real autopilots' (ArduCopter's numbers, PX4's main/sub modes).

The flight is flown in lockstep by a plain pymavlink ground station (mode numbers written out
from the autopilots' tables, not from our modes module); every frame the vehicle sent is
written to the tlog as MAVProxy writes one: an 8-byte big-endian microsecond time, then the
frame's own bytes."""

from __future__ import annotations

import math
import shutil
import struct
import subprocess
import sys
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import InProcessGcs, make_drone
from tests.sim_bridge.test_mavlink_telemetry_messages import ORIGIN, fly_vision

MAVFLIGHTMODES = shutil.which("mavflightmodes.py", path=str(Path(sys.executable).parent))
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
COPTER_GUIDED, COPTER_LOITER, COPTER_LAND = 4, 5, 9
PX4_AUTO, PX4_OFFBOARD, PX4_SUB_LAND = 4, 6, 6
TLOG_EPOCH_S = 1.7e9  # the tlog's wall-clock start; the vehicle's clock counts from 0


def _write_tlog(gcs: InProcessGcs, path: Path) -> None:
    with path.open("wb") as tlog:
        for t_s, message in gcs.received:
            tlog.write(struct.pack(">Q", round((TLOG_EPOCH_S + t_s) * 1e6)))
            tlog.write(bytes(message.get_msgbuf()))


def modes_named(tlog: Path) -> list[str]:
    assert MAVFLIGHTMODES is not None, "pymavlink's tools come with pymavlink"
    run = subprocess.run([sys.executable, MAVFLIGHTMODES, str(tlog)], capture_output=True,
                         text=True, timeout=60, check=True)
    return [line.split("MAV.flightmode=")[1].split()[0]
            for line in run.stdout.splitlines() if "MAV.flightmode=" in line]


def _set_mode(gcs: InProcessGcs, main: int, sub: int = 0) -> None:
    assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, CUSTOM, main, sub) == ACCEPTED


def _take_off(gcs: InProcessGcs) -> None:
    assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == ACCEPTED
    assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, 1.0) == ACCEPTED
    fly_vision(gcs, 5.0)


def test_an_arducopter_flight_reads_as_arducopter_modes(
    write_scenario: ScenarioWriter, tmp_path: Path
) -> None:
    gcs = InProcessGcs(make_drone(write_scenario(), seed=4), autopilot="ardupilot")
    gcs.send(gcs.mav.set_gps_global_origin_encode(1, *ORIGIN))
    fly_vision(gcs, 1.5)
    _set_mode(gcs, COPTER_GUIDED)
    _take_off(gcs)
    _set_mode(gcs, COPTER_LOITER)
    fly_vision(gcs, 1.5)
    _set_mode(gcs, COPTER_LAND)
    fly_vision(gcs, 5.0)
    assert not gcs.sim.armed  # landed and disarmed: a whole flight
    tlog = tmp_path / "arducopter.tlog"
    _write_tlog(gcs, tlog)
    assert modes_named(tlog) == ["STABILIZE", "GUIDED", "LOITER", "LAND"]


def test_a_px4_flight_reads_as_px4_modes(write_scenario: ScenarioWriter, tmp_path: Path
                                         ) -> None:
    gcs = InProcessGcs(make_drone(write_scenario(), seed=4), autopilot="px4")
    fly_vision(gcs, 1.5)
    _take_off(gcs)  # AUTO.TAKEOFF, then AUTO.LOITER (Hold)

    def hold_here() -> None:  # a zero-velocity setpoint stream, as OFFBOARD needs
        gcs.send(gcs.mav.set_position_target_local_ned_encode(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b0000_1101_1100_0111, 0, 0, 0, 0, 0, 0,
            0, 0, 0, 0, 0))

    fly_vision(gcs, 1.5, hold_here)
    _set_mode(gcs, PX4_OFFBOARD)
    fly_vision(gcs, 1.5, hold_here)
    _set_mode(gcs, PX4_AUTO, PX4_SUB_LAND)
    fly_vision(gcs, 5.0)
    assert not gcs.sim.armed
    tlog = tmp_path / "px4.tlog"
    _write_tlog(gcs, tlog)
    modes = modes_named(tlog)
    assert modes[-4:] == ["TAKEOFF", "LOITER", "OFFBOARD", "LAND"], modes
    assert modes[0] in ("ALTCTL", "POSCTL")  # the boot mode (POSCTL falls back without a fix)
