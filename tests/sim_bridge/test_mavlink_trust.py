"""Whom the emulator's vehicle obeys, over real loopback UDP in lockstep: only its ground
station's system id (issue 11, finding 2) and, with a key, only frames signed with it (R8)."""

from __future__ import annotations

import asyncio
import os
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.codec import STALE_TICKS
from groundstation.link.mavlink.signing import load_key, ticks
from sim_bridge.clock import LockstepClock
from sim_bridge.mavlink.endpoint import UdpEndpoint, open_mavlink
from sim_bridge.runner import Runner
from tests.link.mavlink.test_signing import EACH, WRONG_KEY, flip_signature_bit, frames, gcs
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import armed, make_drone
from tests.sim_bridge.test_cli import _assert_one_line_error, _run
from tests.sim_bridge.test_lockstep_udp import _Client, _until
from tests.sim_bridge.test_wire_udp import finish, start_emulator
from tests.support.ports import free_udp_port

Trajectory = list[tuple[float, ...]]


class _Lockstep:
    """A vehicle on a real UDP socket, its clock advanced by the test."""

    def __init__(self, path: Path) -> None:
        self.sim = make_drone(path, seed=11)
        self.runner = Runner(self.sim)
        self.clock = LockstepClock()
        self.runner.use_lockstep(self.clock)
        self.endpoint: UdpEndpoint | None = None
        self.transport: Any = None
        self.client = _Client()

    async def open(self, **options: Any) -> UdpEndpoint:
        loop = asyncio.get_running_loop()
        self.transport, _ = await loop.create_datagram_endpoint(
            lambda: self.client, local_addr=("127.0.0.1", 0))
        self.endpoint = await open_mavlink(
            self.sim, bind=("127.0.0.1", 0), gcs=self.transport.get_extra_info("sockname"),
            now=self.runner.sync, autopilot="generic", **options)
        self.runner.add(self.endpoint)
        return self.endpoint

    async def deliver(self, datagrams: list[bytes], sender: Any = None) -> None:
        """Send each datagram and wait until the vehicle has read them all."""
        assert self.endpoint is not None
        counters = self.endpoint.vehicle.counters
        target = counters.rx_datagrams + len(datagrams)
        for data in datagrams:
            (sender or self.transport).sendto(data, self.endpoint.address)
        await _until(lambda: counters.rx_datagrams == target)

    def close(self) -> None:
        if self.endpoint is not None:
            self.endpoint.close()
        self.transport.close()


def _pack(mav: Any, message: Any) -> bytes:
    return bytes(message.pack(mav))


async def _flight(path: Path, *, stranger: bool) -> tuple[Trajectory, dict[str, int]]:
    """Arm, take off and fly on sticks; a stranger (system 77) lands and rams meanwhile."""
    world = _Lockstep(path)
    endpoint = await world.open()
    loop = asyncio.get_running_loop()
    other, _ = await loop.create_datagram_endpoint(asyncio.DatagramProtocol,
                                                   local_addr=("127.0.0.1", 0))
    operator = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    intruder = mavlink.MAVLink(None, srcSystem=77, srcComponent=190)
    try:
        world.clock.advance_to(1.0)
        for command in (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF):
            await world.deliver([_pack(operator, operator.command_long_encode(
                1, 1, command, 0, 1, 0, 0, 0, 0, 0, 0))])
        for k in range(80):
            await world.deliver([
                _pack(operator, operator.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)),
                _pack(operator, operator.manual_control_encode(1, 150 if 30 < k < 45 else 0,
                                                               0, 0, 0, 0))])
            if stranger and k > 30:
                await world.deliver([
                    _pack(intruder, intruder.command_long_encode(
                        1, 1, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)),
                    _pack(intruder, intruder.manual_control_encode(1, 1000, 0, 0, 0, 0))],
                    sender=other)
            world.clock.advance(0.1)
        assert world.sim.phase.value == "flying" and not world.sim.truth.in_collision
        trajectory: Trajectory = [(p.t_s, p.x_m, p.y_m, p.z_m, p.yaw_rad)
                                  for p in world.sim.trajectory()]
        return trajectory, endpoint.counters()
    finally:
        other.close()
        world.close()


async def test_a_strangers_land_and_sticks_are_ignored_and_counted(
        write_scenario: ScenarioWriter) -> None:
    path = write_scenario()
    alone, quiet = await _flight(path, stranger=False)
    attacked, counters = await _flight(path, stranger=True)
    assert attacked == alone  # the stranger changed nothing
    assert (quiet["rx_not_my_gcs"], counters["rx_not_my_gcs"]) == (0, 2 * 49)


def _key_file(folder: Path) -> Path:
    path = folder / "vehicle.key"
    path.write_bytes(bytes(range(32)))
    os.chmod(path, 0o600)
    return path


def _arm(mav: Any, arm: float) -> bytes:
    return _pack(mav, mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                              arm, 0, 0, 0, 0, 0, 0))


async def test_r8_over_udp_a_signed_vehicle_obeys_only_signed_frames(
        write_scenario: ScenarioWriter, tmp_path: Path) -> None:
    key = load_key(_key_file(tmp_path))
    world = _Lockstep(write_scenario())
    endpoint = await world.open(signing=key)
    stamps = tmp_path / "vehicle.key.timestamp"
    first = int(stamps.read_text())  # saved when the vehicle started
    now = ticks(time.time())
    operator = gcs(key.secret, now)
    try:
        arm_frame = _arm(operator, 1)
        await world.deliver([arm_frame, _arm(operator, 0)])
        await _until(lambda: world.client.count("COMMAND_ACK") == 2)
        assert not armed(world.sim)
        before = endpoint.counters()
        bad = ([arm_frame] * EACH  # replayed: it armed the drone once
               + frames(gcs(None, 0), EACH) + frames(operator, EACH, mavlink1=True)
               + frames(gcs(WRONG_KEY, now + 10), EACH)
               + frames(operator, EACH, edit=flip_signature_bit)
               + frames(gcs(key.secret, now - 2 * STALE_TICKS, link_id=7), EACH))
        loop = asyncio.get_running_loop()
        stranger = _Client()  # the same bad frames from another address
        other, _ = await loop.create_datagram_endpoint(lambda: stranger,
                                                       local_addr=("127.0.0.1", 0))
        for start in range(0, len(bad), 100):  # well inside a socket's receive buffer
            await world.deliver(bad[start:start + 100], sender=other if start % 200 else None)
        world.clock.advance(1.0)  # every stream is due: the stranger is not a peer
        await _until(lambda: world.client.count("HEARTBEAT") >= 2)
        other.close()
        assert stranger.messages == []
        after = endpoint.counters()
        delta = {k: after[k] - before[k] for k in ("accepted", "rx_unsigned", "rx_bad_sig",
                                                  "rx_sig_replay", "rx_sig_stale")}
        assert delta == {"accepted": 0, "rx_unsigned": 2 * EACH, "rx_bad_sig": 2 * EACH,
                         "rx_sig_replay": EACH, "rx_sig_stale": EACH}
        assert not armed(world.sim) and world.client.count("COMMAND_ACK") == 2
        await world.deliver([_arm(operator, 1)])  # the next valid frame
        assert armed(world.sim)
        await _until(lambda: world.client.count("COMMAND_ACK") == 3)
    finally:
        world.close()
    # Saved on close: every frame the vehicle signed (each ACK, each stream message) counted.
    assert int(stamps.read_text()) >= first + endpoint.counters()["tx_frames"]


def test_a_key_file_readable_by_others_is_one_line_and_exit_2(
        write_scenario: ScenarioWriter, tmp_path: Path) -> None:
    path = _key_file(tmp_path)
    os.chmod(path, 0o644)
    result = _run("--scenario", str(write_scenario()), "--mavlink-signing-key", str(path),
                  "--mavlink-port", "0", "--duration-s", "1", "--lockstep")
    _assert_one_line_error(result, "signing key", "readable by others")


@pytest.mark.realtime
async def test_the_ground_station_flies_the_emulator_over_a_signed_link(
        write_scenario: ScenarioWriter, tmp_path: Path) -> None:
    key = _key_file(tmp_path)
    vehicle_port, gcs_port = free_udp_port(), free_udp_port()
    proc = start_emulator(write_scenario(), "--no-camera", "--duration-s", "20",
                          "--mavlink-port", str(vehicle_port),
                          "--mavlink-gcs", f"127.0.0.1:{gcs_port}",
                          "--mavlink-signing-key", str(key))
    try:
        link = MavlinkUdpLink.from_uri(
            f"mavlink+udp://127.0.0.1:{gcs_port}?signing_key={key}&connect_timeout_s=10")
        async with link:
            await link.takeoff(timeout=10.0)
            await link.land(timeout=15.0)
            counters = link.counters
    finally:
        proc.terminate()
    _, score = finish(proc)
    assert counters["accepted"] > 100
    assert counters["rx_unsigned"] == counters["rx_bad_sig"] == 0
    assert score["link"]["rx_unsigned"] == score["link"]["rx_bad_sig"] == 0
    assert score["link"]["accepted"] > 10
