"""Lockstep over real loopback UDP: the caller advances the clock, the endpoint sends what is
due by then, and commands take effect at the virtual time they are handled."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.clock import LockstepClock
from sim_bridge.mavlink.endpoint import open_mavlink
from sim_bridge.runner import Runner
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import make_drone


class _Client(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.messages: list[Any] = []

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        parser = mavlink.MAVLink(None)
        self.messages.extend(parser.parse_buffer(data) or [])

    def count(self, kind: str) -> int:
        return sum(1 for m in self.messages if m.get_type() == kind)


async def _until(predicate: Any) -> None:
    """Let the event loop deliver datagrams (both ways) until `predicate()` holds."""
    async with asyncio.timeout(5):
        while not predicate():
            await asyncio.sleep(0.001)


async def _session(path: Path) -> list[tuple[float, ...]]:
    sim = make_drone(path, seed=11)
    runner = Runner(sim)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    loop = asyncio.get_running_loop()
    transport, client = await loop.create_datagram_endpoint(_Client, local_addr=("127.0.0.1", 0))
    endpoint = await open_mavlink(
        sim, bind=("127.0.0.1", 0), gcs=transport.get_extra_info("sockname"), now=runner.sync,
        autopilot="generic",
    )
    runner.add(endpoint)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    def send(message: Any) -> None:
        transport.sendto(bytes(message.pack(mav)), endpoint.address)

    try:
        clock.advance_to(3.0)
        # Exactly what was due in [0, 3] s, and nothing more while time stands still.
        await _until(lambda: client.count("OBSTACLE_DISTANCE") == 31)
        await asyncio.sleep(0.05)
        assert (client.count("HEARTBEAT"), client.count("ATTITUDE")) == (4, 91)
        for command in (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF):
            send(mav.command_long_encode(1, 1, command, 0, 1, 0, 0, 0, 0, 0, 0))
            await _until(
                lambda c=command: any(
                    m.get_type() == "COMMAND_ACK" and m.command == c for m in client.messages
                )
            )
        assert sim.time_s == 3.0 and sim.armed  # handled at the virtual present
        for k in range(100):  # 10 s of sticks, each handled before time moves on
            send(mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            send(mav.manual_control_encode(1, 150 if k > 40 else 0, 60, 0, -40, 0))
            await _until(lambda k=k: endpoint.vehicle.counters.rx_datagrams == 2 + 2 * (k + 1))
            clock.advance(0.1)
        trajectory: list[tuple[float, ...]] = [
            (p.t_s, p.x_m, p.y_m, p.z_m, p.yaw_rad) for p in sim.trajectory()
        ]
        assert sim.phase.value == "flying" and sim.pose.x_m > 1.0
        return trajectory
    finally:
        endpoint.close()
        transport.close()


async def test_two_lockstep_sessions_over_udp_fly_identical_trajectories(
    write_scenario: ScenarioWriter,
) -> None:
    path = write_scenario("[sim.gusts]\nenabled = true\n[sim.velocity_noise]\nenabled = true\n")
    first = await _session(path)
    second = await _session(path)
    assert len(first) == 50 * 13 + 1
    assert first == second
