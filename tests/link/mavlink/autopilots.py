"""A scripted ArduPilot or PX4 vehicle (`MavlinkPeer`) and the link connected to it, and how
to read what the link sent, written out against the wire (not with the link's own code)."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.control.plant import PlantParams
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from tests.link.mavlink.peer import MavlinkPeer
from tests.link.mavlink.test_adapter import listen_link
from tests.support.ports import free_udp_port

PLANT = PlantParams()  # eq. (1): 7.27 m/s, 0.72 m/s climb, 2.94 rad/s per unit command
TICK_S = 1 / 15  # the control tick: a hand-over must stop the commands within one


@contextlib.asynccontextmanager
async def vehicle_and_link(autopilot: int, *, capabilities: int | None = None,
                           **changes: object,
                           ) -> AsyncIterator[tuple[MavlinkPeer, MavlinkUdpLink]]:
    """The peer playing `autopilot` (its AUTOPILOT_VERSION `capabilities` when given), and a
    link to it with `changes` to the test parameters."""
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port), autopilot=autopilot) as peer:
        if capabilities is not None:
            peer.capabilities = capabilities
        async with listen_link(port, **changes) as link:
            yield peer, link


def setpoint_values(message: Any) -> tuple[float, float, float, float]:
    """(vx, vy, vz, yaw_rate) of a SET_POSITION_TARGET_LOCAL_NED."""
    return message.vx, message.vy, message.vz, message.yaw_rate


def mode_requests(peer: MavlinkPeer) -> list[tuple[float, float, float]]:
    """(param1, param2, param3) of every MAV_CMD_DO_SET_MODE, in order."""
    return [(c.param1, c.param2, c.param3) for c in peer.commands(mavlink.MAV_CMD_DO_SET_MODE)]
