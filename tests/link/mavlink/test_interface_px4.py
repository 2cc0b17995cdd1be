"""The link flies a PX4 vehicle over its wire: OFFBOARD after streaming, AUTO.LAND, sticks in
POSCTL when the vehicle offers no setpoints, hand-over.

Against `MavlinkPeer` playing PX4 (HEARTBEAT autopilot PX4, main mode in bits 16-23 and sub
mode in bits 24-31 of `custom_mode`, AUTO.LOITER after a take-off, OFFBOARD refused unless
setpoints stream above 2 Hz) over real UDP.
"""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.errors import ConfigError
from groundstation.types import Command
from tests.link.mavlink.autopilots import (
    PLANT,
    TICK_S,
    mode_requests,
    setpoint_values,
    vehicle_and_link,
)
from tests.link.mavlink.peer import PX4_OFFBOARD, PX4_POSCTL
from tests.link.mavlink.test_adapter import eventually

PX4 = mavlink.MAV_AUTOPILOT_PX4
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
NO_SETPOINTS = mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2  # AUTOPILOT_VERSION without the bit


async def test_offboard_after_zero_setpoints_stream() -> None:
    async with vehicle_and_link(PX4, setpoint_shaping="gain") as (peer, link):
        assert link.interface == "setpoint"
        await link.takeoff(timeout=3.0)
        assert mode_requests(peer) == [(CUSTOM, 6, 0)]  # OFFBOARD: main mode 6
        assert peer.state.custom_mode == PX4_OFFBOARD
        streamed = [m for _, m in peer.received.setpoints]
        assert len(streamed) >= 3 and all(setpoint_values(m) == (0, 0, 0, 0) for m in streamed)
        before = len(streamed)
        await asyncio.sleep(0.3)  # in OFFBOARD the control tick is the rate source
        assert len(peer.received.setpoints) == before
        link.send_command(Command(forward=-0.2, yaw_ccw=-0.5))
        await eventually(lambda: len(peer.received.setpoints) == before + 1)
    _, setpoint = peer.received.setpoints[-1]
    assert setpoint.coordinate_frame == mavlink.MAV_FRAME_BODY_NED
    assert setpoint_values(setpoint) == pytest.approx(
        (-PLANT.x.gain * 0.2, 0.0, 0.0, PLANT.yaw.gain * 0.5), rel=1e-6)


async def test_land_is_auto_land() -> None:
    async with vehicle_and_link(PX4) as (peer, link):
        await link.takeoff(timeout=3.0)
        await link.land(timeout=3.0)
    assert mode_requests(peer)[-1] == (CUSTOM, 4, 6)  # AUTO (4), sub mode LAND (6)


async def test_without_setpoints_in_autopilot_version_the_sticks_fly_in_posctl() -> None:
    async with vehicle_and_link(PX4, capabilities=NO_SETPOINTS) as (peer, link):
        assert link.interface == "manual"
        await link.takeoff(timeout=3.0)
        link.send_command(Command(forward=0.2, up=0.0))
        await eventually(lambda: bool(peer.received.manual_controls))
    assert mode_requests(peer) == [(CUSTOM, 3, 0)]  # POSCTL after the take-off
    assert peer.received.setpoints == []
    stick = peer.received.manual_controls[0]
    assert (stick.x, stick.z) == (200, 500)  # throttle convention: 500 holds the altitude


async def test_a_pilot_switching_to_position_mode_is_a_hand_over() -> None:
    async with vehicle_and_link(PX4) as (peer, link):
        await link.takeoff(timeout=3.0)
        peer.set_mode_now(PX4_POSCTL)
        await eventually(lambda: link.handed_over, timeout_s=TICK_S)
        link.send_command(Command(forward=0.2))
        assert link.counters["commands_withheld"] == 1


async def test_the_hold_after_take_off_is_not_a_hand_over() -> None:
    async with vehicle_and_link(PX4) as (peer, link):
        await link.takeoff(timeout=3.0)
    assert peer.mode_changes == [PX4_OFFBOARD]  # AUTO.LOITER was the autopilot's own step
    assert not link.handed_over


async def test_setpoints_asked_for_but_not_offered_is_an_error_at_connect() -> None:
    with pytest.raises(ConfigError, match="interface=setpoint: the PX4 vehicle does not list"):
        async with vehicle_and_link(PX4, interface="setpoint", capabilities=NO_SETPOINTS):
            pass
