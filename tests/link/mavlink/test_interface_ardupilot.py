"""The link flies an ArduCopter over its wire: GUIDED, velocity setpoints, LAND, hand-over.

Against `MavlinkPeer` playing ArduPilot (HEARTBEAT autopilot ARDUPILOTMEGA, ArduCopter's mode
numbers, NAV_TAKEOFF refused outside GUIDED) over real UDP.
"""

from __future__ import annotations

import asyncio
import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.errors import CommandDeniedError, ConfigError
from groundstation.types import Command
from tests.link.mavlink.autopilots import (
    PLANT,
    TICK_S,
    mode_requests,
    setpoint_values,
    vehicle_and_link,
)
from tests.link.mavlink.peer import ARDUCOPTER_GUIDED, ARDUCOPTER_LAND, ARDUCOPTER_LOITER
from tests.link.mavlink.test_adapter import eventually

ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


async def test_setpoints_in_guided_after_the_take_off() -> None:
    # `gain`: the steady state alone (the model's lag is test_setpoints.py's)
    async with vehicle_and_link(ARDUPILOT, setpoint_shaping="gain") as (peer, link):
        assert link.interface == "setpoint" and link.autopilot.name == "ArduPilot"
        asked = peer.commands(mavlink.MAV_CMD_REQUEST_MESSAGE)
        assert asked[0].param1 == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        link.send_command(Command(forward=0.5))  # on the ground: not in control yet
        await link.takeoff(timeout=3.0)
        flying = (mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                  mavlink.MAV_CMD_NAV_TAKEOFF)
        order = [c.command for c in peer.received.command_longs if c.command in flying]
        assert order == list(flying)
        assert mode_requests(peer) == [(CUSTOM, ARDUCOPTER_GUIDED, 0)]
        assert peer.received.setpoints == [] and link.counters["commands_withheld"] == 1
        link.send_command(Command(forward=0.5, left=0.25, up=-0.4, yaw_ccw=0.1))
        await eventually(lambda: bool(peer.received.setpoints))
    _, setpoint = peer.received.setpoints[0]
    assert setpoint.coordinate_frame == mavlink.MAV_FRAME_BODY_OFFSET_NED
    ignored = setpoint.type_mask
    assert ignored & 0b111 == 0b111 and ignored & 0b111000 == 0  # position ignored, velocity used
    assert ignored & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    assert not ignored & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    # Eq. (1)'s steady state: forward, right = -left, down = -up, yaw clockwise = -yaw_ccw.
    assert setpoint_values(setpoint) == pytest.approx(
        (PLANT.x.gain * 0.5, -PLANT.y.gain * 0.25, PLANT.altitude.gain * 0.4,
         -PLANT.yaw.gain * 0.1), rel=1e-6)
    assert (setpoint.target_system, setpoint.target_component) == (1, 1)


async def test_local_frame_setpoints_turn_with_the_heading() -> None:
    async with vehicle_and_link(ARDUPILOT, setpoint_frame="local",
                                setpoint_shaping="gain") as (peer, link):
        peer.state.yaw_ned_rad = math.pi / 2  # facing east
        await link.takeoff(timeout=3.0)
        await asyncio.sleep(0.1)  # an ATTITUDE with the new heading
        link.send_command(Command(forward=0.1))
        await eventually(lambda: bool(peer.received.setpoints))
    _, setpoint = peer.received.setpoints[0]
    assert setpoint.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert setpoint_values(setpoint)[:2] == pytest.approx((0.0, PLANT.x.gain * 0.1), abs=1e-6)


@pytest.mark.realtime
async def test_a_refused_mode_stops_the_take_off() -> None:
    async with vehicle_and_link(ARDUPILOT) as (peer, link):
        peer.policies[mavlink.MAV_CMD_DO_SET_MODE] = "deny"
        with pytest.raises(CommandDeniedError, match=r"DO_SET_MODE.*DENIED"):
            await link.takeoff(timeout=3.0)
        assert peer.commands(mavlink.MAV_CMD_NAV_TAKEOFF) == []
        assert not peer.state.armed


async def test_land_is_the_land_mode() -> None:
    async with vehicle_and_link(ARDUPILOT) as (peer, link):
        await link.takeoff(timeout=3.0)
        await link.land(timeout=3.0)
        assert mode_requests(peer)[-1] == (CUSTOM, ARDUCOPTER_LAND, 0)
        assert peer.commands(mavlink.MAV_CMD_NAV_LAND) == []
        link.send_command(Command(forward=0.5))  # landing: the autopilot flies, not us
        assert link.counters["commands_withheld"] == 1


async def test_a_pilot_switching_mode_is_a_hand_over_within_one_tick() -> None:
    async with vehicle_and_link(ARDUPILOT) as (peer, link):
        await link.takeoff(timeout=3.0)
        telemetry = aiter(link.telemetry())
        link.send_command(Command(forward=0.2))
        await eventually(lambda: len(peer.received.setpoints) == 1)
        switched_s = asyncio.get_running_loop().time()
        peer.set_mode_now(ARDUCOPTER_LOITER)  # the RC's mode switch
        await eventually(lambda: link.handed_over, timeout_s=TICK_S)
        assert asyncio.get_running_loop().time() - switched_s < TICK_S
        link.send_command(Command(forward=0.2))  # the next tick's command is not sent
        async with asyncio.timeout(1.0):
            while not (await anext(telemetry)).handed_over:
                pass
        await asyncio.sleep(0.1)
        assert len(peer.received.setpoints) == 1
        counters = link.counters
        assert (counters["handovers"], counters["commands_withheld"]) == (1, 1)
        with pytest.raises(CommandDeniedError, match=r"taken over.*LOITER"):
            await link.land(timeout=1.0)
        assert peer.state.custom_mode == ARDUCOPTER_LOITER  # the pilot keeps it


async def test_a_throttle_convention_is_not_a_setting_that_can_be_wrong() -> None:
    with pytest.raises(ConfigError, match="z_mode=signed: the ArduPilot autopilot reads "
                                          "MANUAL_CONTROL z as throttle"):
        async with vehicle_and_link(ARDUPILOT, z_mode="signed"):
            pass
    async with vehicle_and_link(ARDUPILOT, z_mode="throttle", interface="manual") as (_, link):
        assert link.interface == "manual"


async def test_fixes_go_to_the_vehicle_as_vision_position_estimates() -> None:
    async with vehicle_and_link(ARDUPILOT) as (peer, link):
        peer.state.roll_rad, peer.state.pitch_rad = 0.02, -0.01
        await asyncio.sleep(0.1)
        taken_s = asyncio.get_running_loop().time() - 0.05
        link.send_position(taken_s, x_m=1.0, y_m=0.5, altitude_m=1.2, yaw_rad=0.3, quality=0.5)
        await eventually(lambda: bool(peer.received.visions))
        vehicle_taken_s = peer.vehicle_s() - (asyncio.get_running_loop().time() - taken_s)
    vision = peer.received.visions[0]
    assert (vision.x, vision.y, vision.z) == pytest.approx((1.0, -0.5, -1.2))  # NED
    assert vision.yaw == pytest.approx(-0.3)
    assert (vision.roll, vision.pitch) == pytest.approx((0.02, -0.01))
    assert vision.usec / 1e6 == pytest.approx(vehicle_taken_s, abs=0.02)  # the vehicle's clock
    variances = [vision.covariance[i] for i in (0, 6, 11, 15, 18, 20)]
    assert variances[:3] == pytest.approx([(0.03 / 0.5) ** 2] * 2 + [(0.1 / 0.5) ** 2])
    assert variances[5] == pytest.approx((0.03 / 0.5) ** 2)
    assert sum(vision.covariance) == pytest.approx(sum(variances))  # no cross terms


async def test_the_vehicles_own_position_is_in_the_telemetry() -> None:
    async with vehicle_and_link(ARDUPILOT) as (peer, link):
        peer.state.north_m, peer.state.east_m, peer.state.down_m = 1.5, -0.5, -1.0
        telemetry = aiter(link.telemetry())
        async with asyncio.timeout(1.0):
            while (position := (await anext(telemetry)).position_room_m) in (None, (0, 0, 0)):
                pass
    assert position == pytest.approx((1.5, 0.5, 1.0))  # room: x, y west, z up


async def test_a_vehicle_found_flying_in_guided_is_flown_from_there() -> None:
    """A new flight after a hand-over: the operator switched the vehicle back to GUIDED."""
    async with vehicle_and_link(ARDUPILOT) as (peer, link):
        link.send_command(Command(forward=0.1))  # on the ground, not yet in GUIDED: withheld
        state = peer.state
        state.armed, state.landed_state = True, mavlink.MAV_LANDED_STATE_IN_AIR
        peer.send_status_now()
        peer.set_mode_now(ARDUCOPTER_GUIDED)
        await eventually(lambda: link.counters["commands_withheld"] == 1 and not link.handed_over)
        await asyncio.sleep(0.3)  # a heartbeat after the flight state
        link.send_command(Command(forward=0.1))
        await eventually(lambda: bool(peer.received.setpoints))
        peer.set_mode_now(ARDUCOPTER_LOITER)  # and a pilot may take it back
        await eventually(lambda: link.handed_over)
