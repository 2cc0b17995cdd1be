"""Several vehicles and moving obstacles in one emulated room, over real loopback UDP.

Lockstep: the test advances the virtual clock, each vehicle's endpoint sends what is due by
then to its own ground station (a plain asyncio socket decoding pymavlink frames), and
commands take effect at the virtual time they are handled.
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.scenario import load_scenario
from sim_bridge.clock import LockstepClock
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import SimDrone
from sim_bridge.fleet import Fleet
from sim_bridge.mavlink.endpoint import UdpEndpoint, open_mavlink
from sim_bridge.runner import Runner
from sim_bridge.truth_publisher import TruthPublisher, open_session
from tests.support.paths import REPO_ROOT
from tests.support.ports import free_tcp_port
from tests.support.rooms import CROSSING_BOX, SQUARE_ROOM

ROOM = SQUARE_ROOM.format(name="shared_room") + """
[sensing]
range_m = 2.0
"""

TWO_FACING = ROOM + """
[[vehicles]]
name = "west"
start = [0.8, 1.75]
goal = [3.0, 1.75]
system_id = 7
[[vehicles]]
name = "east"
start = [2.2, 1.75]
goal = [0.5, 1.75]
system_id = 9
"""

BOX_AHEAD_S = 3.9  # CROSSING_BOX's centre straight ahead of (0.5, 1.75)
BOX_AHEAD_CM = 90  # 1.5 - 0.1 - 0.5 m


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "room.toml"
    path.write_text(text, encoding="utf-8")
    return path


class _Gcs(asyncio.DatagramProtocol):
    """One ground station's socket: every frame it gets, decoded by its own parser."""

    def __init__(self) -> None:
        self.messages: list[Any] = []
        self._parser = mavlink.MAVLink(None)

    def datagram_received(self, data: bytes, addr: tuple[str | Any, int]) -> None:
        self.messages.extend(self._parser.parse_buffer(data) or [])

    def of_type(self, kind: str) -> list[Any]:
        return [m for m in self.messages if m.get_type() == kind]


async def _until(predicate: Any) -> None:
    async with asyncio.timeout(5):
        while not predicate():
            await asyncio.sleep(0.001)


class _Link:
    """A vehicle's endpoint and its ground station's socket on loopback."""

    def __init__(self, endpoint: UdpEndpoint, transport: Any, gcs: _Gcs) -> None:
        self.endpoint, self.transport, self.gcs = endpoint, transport, gcs
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)

    def send(self, message: Any) -> None:
        self.transport.sendto(bytes(message.pack(self.mav)), self.endpoint.address)

    def close(self) -> None:
        self.endpoint.close()
        self.transport.close()


async def _serve(sims: list[SimDrone], runner: Runner) -> list[_Link]:
    loop = asyncio.get_running_loop()
    links = []
    for sim in sims:
        transport, gcs = await loop.create_datagram_endpoint(
            _Gcs, local_addr=("127.0.0.1", 0))
        endpoint = await open_mavlink(
            sim, bind=("127.0.0.1", 0), gcs=transport.get_extra_info("sockname"),
            now=runner.sync, autopilot="generic")
        runner.add(endpoint)
        links.append(_Link(endpoint, transport, gcs))
    return links


async def _fly_at_each_other(path: Path) -> tuple[Fleet, list[_Link], list[Any]]:
    scenario = load_scenario(path)
    fleet = Fleet(scenario, sim_config_from_scenario(scenario), camera=False)
    runner = Runner(fleet)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    links = await _serve(fleet.drones, runner)
    try:
        clock.advance_to(1.0)
        await _until(lambda: all(link.gcs.of_type("HEARTBEAT") for link in links))
        for link, sim in zip(links, fleet.drones, strict=True):
            sysid = sim.config.system_id
            for command in (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF):
                link.send(link.mav.command_long_encode(sysid, 1, command, 0, 1, 0, 0, 0, 0, 0, 0))
                await _until(lambda g=link.gcs, c=command: any(
                    m.command == c for m in g.of_type("COMMAND_ACK")))
        clock.advance_to(6.0)  # both up at the take-off height
        scans = [fleet.drones[0].scan_range()]
        for k in range(40):  # up to 4 s of sticks: west forward, east backward (both face +x)
            if fleet.drones[0].truth.in_collision:
                break
            for link, sim, x in zip(links, fleet.drones, (400, -400), strict=True):
                link.send(link.mav.heartbeat_encode(
                    mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0))
                link.send(link.mav.manual_control_encode(sim.config.system_id, x, 0, 500, 0, 0))
            await _until(lambda k=k: all(
                link.endpoint.vehicle.counters.rx_datagrams >= 2 + 2 * (k + 1) for link in links))
            clock.advance(0.1)
        return fleet, links, scans
    finally:
        for link in links:
            link.close()


def test_two_vehicles_each_answer_their_own_ground_station_and_collide(tmp_path: Path) -> None:
    fleet, links, scans = asyncio.run(_fly_at_each_other(_write(tmp_path, TWO_FACING)))
    west, east = fleet.drones
    # Each ground station hears one vehicle only, under its own system id, and was obeyed.
    for link, sysid in zip(links, (7, 9), strict=True):
        assert {m.get_srcSystem() for m in link.gcs.messages} == {sysid}
        acks = link.gcs.of_type("COMMAND_ACK")
        assert [a.result for a in acks] == [mavlink.MAV_RESULT_ACCEPTED] * 2
    # At the take-off height, west's range sensor saw east ahead: 1.4 m apart, east's disc
    # (0.2 m) in the way, the central sectors' rays a little off axis.
    scan = scans[0]
    assert scan is not None
    ahead = [d for d in scan.distances_m[8:10] if d is not None]
    assert ahead and min(ahead) == pytest.approx(1.4 - 0.2, abs=0.01)
    # They flew into each other: one collision each, with the other.
    assert west.truth.summary()["collided_with"] == ["vehicle east"]
    assert east.truth.summary()["collided_with"] == ["vehicle west"]
    separation = west.truth.summary()["min_vehicle_separation_m"]
    assert separation < 2 * west.config.disc_radius_m


async def _watch_box(path: Path) -> list[Any]:
    scenario = load_scenario(path)
    sim = SimDrone(scenario, sim_config_from_scenario(scenario), camera=False)
    runner = Runner(sim)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    (link,) = await _serve([sim], runner)
    try:
        for t_s in (2.0, BOX_AHEAD_S, 5.5):
            clock.advance_to(t_s)
            await _until(lambda t=t_s: any(
                m.time_usec == round(t * 1e6) for m in link.gcs.of_type("OBSTACLE_DISTANCE")))
            if t_s == BOX_AHEAD_S:
                truth = sim.truth_sample()["moving_obstacles"]
        return [link.gcs.of_type("OBSTACLE_DISTANCE"), truth]
    finally:
        link.close()


def test_the_range_sensor_meets_a_moving_box_where_and_when_predicted(tmp_path: Path) -> None:
    text = ROOM.replace("start = [0.5, 0.5]", "start = [0.5, 1.75]") + CROSSING_BOX
    frames, truth = asyncio.run(_watch_box(_write(tmp_path, text)))
    by_time = {m.time_usec: m for m in frames}
    ahead = by_time[round(BOX_AHEAD_S * 1e6)]
    before, after = by_time[2_000_000], by_time[5_500_000]
    centre = slice(8, 10)  # the two sectors either side of the forward axis
    assert all(abs(d - BOX_AHEAD_CM) <= 1 for d in ahead.distances[centre])
    # Not there yet, and gone past: only the far wall (3.0 m, beyond the 2 m range) ahead.
    assert all(d > before.max_distance for d in before.distances[centre])
    assert all(d > after.max_distance for d in after.distances[centre])
    assert truth == [{"x_m": pytest.approx(1.4), "y_m": pytest.approx(1.65),
                      "width_m": pytest.approx(0.2), "depth_m": pytest.approx(0.2)}]


def test_a_moving_box_that_walks_into_a_hovering_drone_is_a_collision(tmp_path: Path) -> None:
    text = ROOM.replace("start = [0.5, 0.5]", "start = [1.5, 1.75]").replace(
        "goal = [3.0, 3.0]", "goal = [3.0, 1.75]") + CROSSING_BOX.replace(
        "[[1.5, 0.3], [1.5, 3.2]]", "[[1.5, 0.3], [1.5, 3.2]]\nloop = true")
    scenario = load_scenario(_write(tmp_path, text))
    sim = SimDrone(scenario, sim_config_from_scenario(scenario), camera=False)
    sim.arm()
    sim.takeoff()
    sim.step_to(20.0)  # it hovers; the looping box passes up, down and up again
    assert sim.truth.summary()["collided_with"] == ["moving obstacle 0"]
    # Its leading edge (0.1 m) meets the drone's disc (0.2 m) 0.3 m before its centre would:
    # up from y = 0.3 at t = 1 s, back down from y = 3.2 at 6.8 s, up again from 12.6 s.
    predicted_s = [1.0 + (1.75 - 0.3 - 0.3) / 0.5, 6.8 + (3.2 - 1.75 - 0.3) / 0.5,
                   12.6 + (1.75 - 0.3 - 0.3) / 0.5]
    assert [c.t_s for c in sim.truth.collisions] == pytest.approx(predicted_s, abs=0.01)


def test_the_command_line_serves_each_vehicle_and_scores_each(tmp_path: Path) -> None:
    path = _write(tmp_path, TWO_FACING)
    result = subprocess.run(
        [sys.executable, "-m", "sim_bridge", "--scenario", str(path), "--lockstep",
         "--duration-s", "0.5", "--mavlink-port", "0", "--no-camera"],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert any(line.startswith("sim_bridge: vehicle west: mavlink: udp 127.0.0.1:")
               and "system 7 " in line and "127.0.0.1:14550" in line for line in lines)
    assert any(line.startswith("sim_bridge: vehicle east: mavlink: udp 127.0.0.1:")
               and "system 9 " in line and "127.0.0.1:14551" in line for line in lines)
    score = json.loads(lines[-1])
    assert score["schema"] == "sim_bridge.fleet_score/1"
    assert [v["vehicle"] for v in score["vehicles"]] == ["west", "east"]
    assert [v["schema"] for v in score["vehicles"]] == ["sim_bridge.score/1"] * 2
    assert score["collisions"] == 0


@pytest.mark.parametrize(("text", "options", "message"), [
    (TWO_FACING.replace("system_id = 9", "system_id = 7"), (),
     "[vehicles[1]] system_id: 7 is already vehicles[0]'s"),
    (TWO_FACING, ("--mavlink-port", "65535"),
     "--mavlink-port 65535 + 1 for a later vehicle: beyond port 65535"),
])
def test_a_bad_fleet_is_one_line_on_stderr(
    tmp_path: Path, text: str, options: tuple[str, ...], message: str
) -> None:
    path = _write(tmp_path, text)
    result = subprocess.run(
        [sys.executable, "-m", "sim_bridge", "--scenario", str(path), "--no-camera", *options],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2 and result.stdout == ""
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("sim_bridge: error: ") and message in line


def test_each_vehicle_publishes_its_truth_with_the_moving_box_on_zenoh(tmp_path: Path) -> None:
    scenario = load_scenario(_write(tmp_path, TWO_FACING + CROSSING_BOX))
    fleet = Fleet(scenario, sim_config_from_scenario(scenario), camera=False)
    runner = Runner(fleet)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    emulator = open_session([endpoint], [])
    listener = open_session([], [endpoint])
    try:
        truth = listener.declare_subscriber("sim/*/truth")
        publishers = [TruthPublisher(sim, emulator) for sim in fleet.drones]
        for publisher in publishers:
            runner.add(publisher)
        samples: list[dict[str, Any]] = []

        def receive(until: Any) -> None:
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline and not until():
                while (sample := truth.try_recv()) is not None:
                    samples.append(json.loads(sample.payload.to_bytes()))
                time.sleep(0.005)

        def heard_both() -> bool:
            clock.advance(0.05)  # time moves until the sessions have met
            return {s["vehicle"] for s in samples} == {"west", "east"}

        receive(heard_both)
        clock.advance_to(BOX_AHEAD_S)

        def at_box() -> dict[str, dict[str, Any]]:
            return {s["vehicle"]: s for s in samples if s["t_s"] == BOX_AHEAD_S}

        receive(lambda: len(at_box()) == 2)
        assert set(at_box()) == {"west", "east"}
        for seen in at_box().values():
            (box,) = seen["moving_obstacles"]
            assert (box["x_m"], box["y_m"]) == (pytest.approx(1.4), pytest.approx(1.65))
        for publisher in publishers:
            publisher.close()
    finally:
        listener.close()  # type: ignore[no-untyped-call]
        emulator.close()  # type: ignore[no-untyped-call]
