"""The ground station's AR.Drone adapter against the emulator, over real loopback sockets."""

from __future__ import annotations

import asyncio
import math
import socket
from collections.abc import AsyncIterator, Callable
from pathlib import Path

import pytest

from groundstation.errors import CommandDeniedError, LinkTimeoutError
from groundstation.link.ardrone.adapter import ArdroneUdpLink
from groundstation.link.ardrone.config import ArdroneLimits
from groundstation.link.ardrone.navdata import DroneState
from groundstation.types import HOVER, Command, FlightState, Telemetry
from sim_bridge.drone import VehiclePhase as Phase
from tests.link.ardrone.proxies import UdpProxy
from tests.sim_bridge.ardrone_emulator import (
    TEST_LINK,
    RunningEmulator,
    TruthRecord,
    com_lost,
    in_emergency,
    running_emulator,
    same,
    scenario_file,
)
from tests.sim_bridge.helpers import phase

pytestmark = pytest.mark.realtime

LOW_TAKEOFF = "[sim]\ntakeoff_height_m = 0.6\n"


def link_for(emulator: RunningEmulator, **query: object) -> ArdroneUdpLink:
    return ArdroneUdpLink.from_uri(emulator.uri(**query), TEST_LINK)


async def eventually(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    async with asyncio.timeout(timeout_s):
        while not condition():
            await asyncio.sleep(0.01)
    assert condition(), what


async def fly_for(link: ArdroneUdpLink, command: Command, seconds: float) -> None:
    """Send `command` at the control loop's 15 Hz for `seconds`."""
    loop = asyncio.get_running_loop()
    end = loop.time() + seconds
    while loop.time() < end:
        link.send_command(command)
        await asyncio.sleep(1 / 15)


async def samples(stream: AsyncIterator[Telemetry], count: int) -> list[Telemetry]:
    got: list[Telemetry] = []
    async with asyncio.timeout(5.0):
        async for sample in stream:
            got.append(sample)
            if len(got) == count:
                return got
    raise AssertionError("the telemetry stream ended")


def matches(sample: Telemetry, truth: TruthRecord) -> bool:
    """The sample is what the drone was in this record (float32 and whole mm on the wire)."""
    return (
        abs(sample.altitude_m - truth.z_m) <= 0.0006
        and abs(sample.vx_body_mps - truth.v_forward_mps) <= 1e-5
        and abs(sample.vy_body_mps - truth.v_left_mps) <= 1e-5
        and abs(sample.vz_mps - truth.vz_mps) <= 1e-5
        and abs(math.remainder(sample.yaw_rad - truth.yaw_rad, math.tau)) <= 1e-6
        and sample.battery_pct == round(truth.battery_pct)
    )


async def test_connect_switches_to_demo_mode_bottom_camera_and_the_limits(tmp_path: Path) -> None:
    limits = ArdroneLimits(euler_angle_max_rad=0.15, control_vz_max_mmps=500.0,
                           control_yaw_radps=1.2, altitude_max_mm=2500)
    async with running_emulator() as emulator:
        vehicle = emulator.endpoint.vehicle
        assert vehicle.state_bits() & DroneState.NAVDATA_BOOTSTRAP
        async with link_for(emulator, euler_angle_max_rad=0.15, control_vz_max_mmps=500,
                            control_yaw_radps=1.2, altitude_max_mm=2500) as link:
            state = vehicle.state_bits()
            assert state & DroneState.NAVDATA_DEMO and not state & DroneState.NAVDATA_BOOTSTRAP
            assert not state & DroneState.COMMAND_ACK  # every exchange ended with CTRL 5
            assert vehicle.video_channel == 1
            assert vehicle.limits == limits == link.limits
            counters = link.counters
            assert counters["configs_acknowledged"] == 9 and counters["configs_failed"] == 0
            assert emulator.endpoint.counters()["configs_applied"] == 9
            assert counters["telemetry_samples"] >= 1 and link.connected


async def test_telemetry_matches_the_truth_on_the_ground_and_in_flight(tmp_path: Path) -> None:
    async with (
        running_emulator(scenario_file(tmp_path, LOW_TAKEOFF)) as emulator,
        link_for(emulator) as link,
    ):
        stream = link.telemetry()
        on_ground = (await samples(stream, 1))[0]
        assert on_ground.flight_state is FlightState.LANDED and not on_ground.armed
        await link.takeoff(timeout=10.0)
        await fly_for(link, Command(forward=0.05, left=-0.03, up=0.1, yaw_ccw=0.2), 1.0)
        moving = await samples(stream, 10)
        checked = 0
        for sample in moving:
            # Sent at most a few milliseconds before it was received.
            window = emulator.truth.around(emulator.sim_time_s(sample.time_s), 0.05)
            assert any(matches(sample, truth) for truth in window), sample
            assert sample.flight_state is FlightState.FLYING and sample.armed
            checked += 1
        assert checked == 10
        assert max(abs(s.vx_body_mps) for s in moving) > 0.1  # it was moving
        rejected = {k: v for k, v in link.counters.items() if k.startswith("navdata_")
                    and k not in ("navdata_accepted", "navdata_resyncs") and v}
        assert rejected == {}


async def test_takeoff_move_and_land(tmp_path: Path) -> None:
    async with running_emulator(scenario_file(tmp_path, LOW_TAKEOFF)) as emulator:
        sim = emulator.sim
        async with link_for(emulator) as link:
            await link.takeoff(timeout=10.0)
            assert phase(sim) is Phase.FLYING and sim.pose.z_m == pytest.approx(0.6, abs=0.02)
            assert emulator.endpoint.counters()["ftrims"] == TEST_LINK.ftrim_repeats
            x0 = sim.pose.x_m
            await fly_for(link, Command(forward=0.08), 1.5)
            assert sim.pose.x_m - x0 > 0.2
            link.send_command(HOVER)
            await link.land(timeout=10.0)
            assert phase(sim) is Phase.LANDED and not sim.armed and not sim.crashed


async def test_a_takeoff_with_a_flat_battery_is_refused(tmp_path: Path) -> None:
    flat = scenario_file(tmp_path, "[sim.battery]\nstart_pct = 5.0\n")
    async with running_emulator(flat) as emulator, link_for(emulator) as link:
        with pytest.raises(CommandDeniedError, match="battery too low"):
            await link.takeoff(timeout=3.0)
        assert emulator.sim.phase is Phase.LANDED


async def test_emergency_cuts_the_motors_and_a_reset_clears_it(tmp_path: Path) -> None:
    async with running_emulator(scenario_file(tmp_path, LOW_TAKEOFF)) as emulator:
        sim = emulator.sim
        async with link_for(emulator) as link:
            await link.takeoff(timeout=10.0)
            await link.emergency(timeout=2.0)
            assert sim.crashed and phase(sim) is Phase.LANDED and not sim.armed  # it fell
            stream = link.telemetry()
            assert (await samples(stream, 1))[0].flight_state is FlightState.EMERGENCY
            await link.emergency(timeout=2.0)  # already: does not toggle it off
            assert in_emergency(emulator.endpoint.vehicle)
            with pytest.raises(CommandDeniedError, match="emergency"):
                await link.takeoff(timeout=2.0)
            await link.reset_emergency(timeout=2.0)
            assert not in_emergency(emulator.endpoint.vehicle)
            sample = (await samples(stream, 1))[0]
            assert sample.flight_state is FlightState.LANDED
            counters = emulator.endpoint.counters()
            assert counters["emergencies"] == 1 and counters["emergency_resets"] == 1


async def test_the_keepalive_carries_a_slow_caller_and_holds_a_silent_one(tmp_path: Path) -> None:
    async with running_emulator(scenario_file(tmp_path, LOW_TAKEOFF)) as emulator:
        sim, vehicle = emulator.sim, emulator.endpoint.vehicle
        async with link_for(emulator) as link:
            await link.takeoff(timeout=10.0)
            accepted_before = vehicle.parser.counters.accepted
            loop = asyncio.get_running_loop()
            start = loop.time()
            for _ in range(5):  # 2.5 Hz instead of 15 Hz: each command within command_timeout_s
                link.send_command(Command(forward=0.05))
                await asyncio.sleep(0.4)
                assert same(sim.stick, Command(forward=0.05))  # held, not dropped to hover
            rate = (vehicle.parser.counters.accepted - accepted_before) / (loop.time() - start)
            assert rate > 2 * 15  # REF + PCMD at about 30 Hz, not the caller's 2.5 Hz
            assert sim.state.v_forward_mps > 0.15
            # Now silent: after command_timeout_s the keep-alive sends the hover PCMD.
            await asyncio.sleep(TEST_LINK.command_timeout_s + 2.5)
            assert sim.stick == HOVER and abs(sim.state.v_forward_mps) < 0.05
            assert phase(sim) is Phase.FLYING  # still flying: the link is healthy
            assert vehicle.counters.com_lost == 0
            assert link.counters["caller_silences"] == 1 and link.counters["keepalive_hover"] > 30


async def test_a_silent_ground_station_makes_the_drone_hover_at_2_s_then_land(
        tmp_path: Path) -> None:
    """R5 for the AR.Drone: the uplink cut by a proxy; 0.5 s changes nothing."""
    async with running_emulator(scenario_file(tmp_path, LOW_TAKEOFF)) as emulator:
        sim, vehicle = emulator.sim, emulator.endpoint.vehicle
        at_port = emulator.ports[0]
        async with (
            UdpProxy(("127.0.0.1", at_port)) as proxy,
            link_for(emulator, at_port=proxy.port) as link,
        ):
            await link.takeoff(timeout=10.0)
            command = Command(forward=0.04)

            async def control_loop() -> None:
                while True:
                    link.send_command(command)
                    await asyncio.sleep(1 / 15)

            loop_task = asyncio.create_task(control_loop())
            try:
                await asyncio.sleep(0.5)
                proxy.uplink_cut = True
                await asyncio.sleep(0.5)
                proxy.uplink_cut = False
                await asyncio.sleep(0.3)
                assert vehicle.counters.com_lost == 0 and same(sim.stick, command)
                proxy.uplink_cut = True
                cut_s = sim.time_s
                lost_s = landing_s = math.nan
                async with asyncio.timeout(6.0):
                    while math.isnan(landing_s):
                        if math.isnan(lost_s) and com_lost(vehicle):
                            lost_s = sim.time_s
                        if phase(sim) is Phase.LANDING:
                            landing_s = sim.time_s
                        await asyncio.sleep(0.005)
                assert 2.0 - 0.01 <= lost_s - cut_s <= 2.0 + 0.15  # 0.01: physics-step rounding
                assert landing_s - lost_s == pytest.approx(1.0, abs=0.1)
                # Until the loss it flew the held command; then it hovered.
                before = emulator.truth.at(cut_s + 1.9)
                assert before.v_forward_mps > 0.2 and before.phase is Phase.FLYING
                assert sim.stick == HOVER
                await eventually(lambda: phase(sim) is Phase.LANDED, 5.0, "landed")
                assert vehicle.counters.com_lost_landings == 1 and not sim.crashed
                # The uplink is back: the drone, in bootstrap since the loss, is configured
                # again and streams demo navdata.
                proxy.uplink_cut = False
                await eventually(lambda: link.counters["reconfigurations"] >= 1
                                 and link.limits is not None and link.connected, 8.0,
                                 "configured again")
                assert vehicle.state_bits() & DroneState.NAVDATA_DEMO
                assert (await samples(link.telemetry(), 1))[0].flight_state is FlightState.LANDED
                assert vehicle.counters.com_regained == 1
            finally:
                loop_task.cancel()


async def test_malformed_at_datagrams_are_counted_and_change_nothing(tmp_path: Path) -> None:
    async with running_emulator() as emulator, link_for(emulator) as link:
        counters = emulator.endpoint.vehicle.parser.counters
        before = (counters.malformed, counters.unknown, counters.datagrams_too_long,
                  counters.non_finite)
        junk = [b"garbage\r", b"AT*PCMD=5,1,2,3\r", b"AT*REF=abc\r", b"AT*LED=7,1,2,3\r",
                b"A" * 2000, b"AT*PCMD=9,1,2143289344,0,0,0\r", b"AT*REF=10,512"]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
            for datagram in junk:
                raw.sendto(datagram, ("127.0.0.1", emulator.ports[0]))
        await asyncio.sleep(0.3)
        after = (counters.malformed, counters.unknown, counters.datagrams_too_long,
                 counters.non_finite)
        # garbage, PCMD with too few arguments, REF with a word, the unterminated REF;
        # LED is unknown; the long datagram is rejected whole; the NaN PCMD is non-finite.
        assert [a - b for a, b in zip(after, before, strict=True)] == [4, 1, 1, 1]
        assert emulator.sim.phase is Phase.LANDED  # the REF=10,512 without CR did nothing
        assert link.connected and emulator.endpoint.vehicle.counters.com_lost == 0
        assert counters.accepted + counters.malformed + counters.unknown + (
            counters.stale_sequence + counters.non_finite) == counters.commands()


async def test_no_nan_is_ever_sent(tmp_path: Path) -> None:
    async with running_emulator() as emulator, link_for(emulator) as link:
        sim = emulator.sim
        for bad in (Command(forward=math.nan), Command(up=math.inf, left=0.2),
                    Command(yaw_ccw=-math.inf)):
            link.send_command(bad)
            await asyncio.sleep(0.05)
            assert sim.stick == HOVER
        link.send_command(Command(forward=7.0, left=-3.0))
        await asyncio.sleep(0.05)
        assert same(sim.stick, Command(forward=1.0, left=-1.0))
        assert link.counters["tx_nan_zeroed"] == 3 and link.counters["tx_clamped"] == 1
        assert link.counters["at_nan_dropped"] == 0  # nothing non-finite reached the encoder
        assert emulator.endpoint.vehicle.parser.counters.non_finite == 0


async def test_nobody_there_times_out_the_connect_and_says_what_it_tried() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as quiet:
        quiet.bind(("127.0.0.1", 0))  # a port that answers nothing
        quiet.settimeout(1.0)
        port = quiet.getsockname()[1]
        link = ArdroneUdpLink.from_uri(
            f"ardrone://127.0.0.1?at_port={port}&navdata_port={port}&video_port={port}"
            "&connect_timeout_s=0.8")
        loop = asyncio.get_running_loop()
        start = loop.time()
        with pytest.raises(LinkTimeoutError, match=r"nothing on the navdata port after \d+ "
                                                   "wake-ups"):
            await link.__aenter__()
        assert loop.time() - start < 1.3
        assert quiet.recv(64)  # the wake-up (or an AT keep-alive) did arrive


async def test_a_restarted_ground_station_finds_the_drone_flying_and_leaves_it_so(
        tmp_path: Path) -> None:
    async with running_emulator(scenario_file(tmp_path, LOW_TAKEOFF)) as emulator:
        sim = emulator.sim
        async with link_for(emulator) as first:
            await first.takeoff(timeout=10.0)
            first.send_command(Command(forward=0.05))
        # Leaving sent the hover PCMD; a new ground station connects well within 2 s.
        assert same(sim.stick, HOVER)
        async with link_for(emulator) as second:
            await asyncio.sleep(0.5)
            assert phase(sim) is Phase.FLYING  # not told to land by a fresh REF
            await second.takeoff(timeout=1.0)  # already flying: returns at once
            await second.land(timeout=10.0)
        counters = emulator.endpoint.counters()
        assert counters["landings"] == 1 and counters["com_lost"] == 0
