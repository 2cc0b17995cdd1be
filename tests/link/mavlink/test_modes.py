"""The autopilots' mode encodings (checked against pymavlink's own tables and MAVProxy's
names) and the hand-over rule."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.modes import (
    ARDUPILOT,
    GENERIC,
    PX4,
    ModeWatch,
    choose_interface,
    mode_name,
    profile_for,
)

CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV = mavlink.MAVLink(None)


def heartbeat(autopilot: int, custom_mode: int) -> object:
    return MAV.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, autopilot, CUSTOM, custom_mode,
                                mavlink.MAV_STATE_ACTIVE)


def test_each_mode_reads_back_under_its_name() -> None:
    for profile, autopilot, names in (
            (ARDUPILOT, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, ("GUIDED", "LOITER", "LAND")),
            (PX4, mavlink.MAV_AUTOPILOT_PX4, ("OFFBOARD", "POSCTL", "LAND"))):
        modes = (profile.setpoint_mode, profile.manual_mode, profile.land_mode)
        assert profile_for(heartbeat(autopilot, 0)) is profile
        for mode, name in zip(modes, names, strict=True):
            assert mode is not None
            assert mode_name(heartbeat(autopilot, mode.custom_mode)) == name
    assert ARDUPILOT.setpoint_mode is not None and PX4.land_mode is not None
    assert ARDUPILOT.setpoint_mode.set_mode_params[:3] == (CUSTOM, 4, 0)
    assert PX4.land_mode.set_mode_params[:3] == (CUSTOM, 4, 6)  # AUTO, sub mode LAND
    assert profile_for(heartbeat(mavlink.MAV_AUTOPILOT_GENERIC, 3)) is GENERIC


def test_the_z_convention_and_the_interface_follow_the_autopilot() -> None:
    assert (ARDUPILOT.z_mode, PX4.z_mode, GENERIC.z_mode) == ("throttle", "throttle", "signed")
    assert choose_interface(PX4, "auto", None) == "setpoint"
    assert choose_interface(PX4, "auto", False) == "manual"
    assert choose_interface(GENERIC, "auto", None) == "manual"
    with pytest.raises(ValueError, match="generic vehicle has no setpoint mode"):
        choose_interface(GENERIC, "setpoint", None)


def test_a_hand_over_is_an_unasked_mode_of_an_armed_vehicle_once() -> None:
    watch = ModeWatch(PX4)
    hold, offboard = 4 << 16 | 3 << 24, PX4.setpoint_mode
    assert offboard is not None
    assert not watch.observe(hold, armed=True)  # no mode of ours yet: the autopilot's own
    before = watch.switching(offboard)
    assert not watch.observe(hold, armed=True)  # still leaving it
    assert not watch.observe(offboard.custom_mode | 0x1234, armed=True)  # low bits: not a mode
    assert watch.shows(offboard)
    watch.settled(offboard)
    assert not watch.observe(hold, armed=False)  # disarmed: nobody flies it
    assert watch.observe(hold, armed=True) and watch.handed_over
    assert not watch.observe(3 << 16, armed=True)  # latched: reported once
    assert before == frozenset()
