"""The loopback pair's seeded impairments, and that it runs on any Clock (lockstep too)."""

from __future__ import annotations

import asyncio

import pytest

from groundstation.errors import LinkTimeoutError
from groundstation.link.loopback import Impairment, LoopbackVehicle, loopback_pair
from groundstation.types import Command, FlightState, Telemetry


def sample(time_s: float, battery: float = 50.0) -> Telemetry:
    return Telemetry(time_s, 0, 0, 0, 1.0, 0, 0, 0, battery, True, FlightState.FLYING)


def recorder(vehicle: LoopbackVehicle) -> list[int]:
    got: list[int] = []
    vehicle.on_command = lambda cmd: got.append(round(cmd.forward * 10_000))
    return got


async def send_numbered(uplink: Impairment, seed: int, count: int = 2000) -> list[int]:
    link, vehicle = loopback_pair(uplink=uplink, seed=seed)
    got = recorder(vehicle)
    vehicle.heartbeat()
    async with link:
        for i in range(count):
            link.send_command(Command(forward=i / 10_000))
            if uplink.latency_s or uplink.jitter_s:
                await asyncio.sleep(0.0005)
        await asyncio.sleep(uplink.latency_s + uplink.jitter_s + 0.1)
    return got


async def test_loss_is_seeded_and_near_its_rate() -> None:
    lossy = Impairment(loss=0.2)
    first = await send_numbered(lossy, seed=1)
    assert 0.77 < len(first) / 2000 < 0.83
    assert first == await send_numbered(lossy, seed=1)
    assert first != await send_numbered(lossy, seed=2)


async def test_duplicates_are_delivered_twice() -> None:
    got = await send_numbered(Impairment(duplicate=0.1), seed=3)
    extra = len(got) - len(set(got))
    assert 150 < extra < 250 and set(got) == set(range(2000))


async def test_jitter_reorders_but_loses_nothing() -> None:
    got = await send_numbered(Impairment(latency_s=0.01, jitter_s=0.03), seed=4, count=300)
    assert sorted(got) == list(range(300))
    assert got != sorted(got)


async def test_latency_delays_the_downlink() -> None:
    link, vehicle = loopback_pair(downlink=Impairment(latency_s=0.08))
    vehicle.heartbeat()
    async with link:
        loop = asyncio.get_running_loop()
        start = loop.time()
        vehicle.publish_telemetry(sample(start, battery=12))
        async with asyncio.timeout(1.0):
            async for got in link.telemetry():
                if got.battery_pct == 12:
                    break
        assert loop.time() - start >= 0.08


async def test_a_cut_direction_carries_nothing() -> None:
    link, vehicle = loopback_pair()
    got = recorder(vehicle)
    vehicle.heartbeat()
    async with link:
        link.send_command(Command(forward=0.0001))
        link.uplink.impairment = Impairment(loss=1.0)
        for _ in range(10):
            link.send_command(Command(forward=0.0002))
    assert got == [1]
    assert link.counters["uplink_dropped"] == 10 and link.counters["uplink_sent"] == 11


class StepClock:
    """A lockstep clock: time moves only when the test says so."""

    def __init__(self) -> None:
        self.now = 0.0
        self._moved = asyncio.Event()

    def now_s(self) -> float:
        return self.now

    async def sleep_until(self, deadline_s: float) -> None:
        while self.now < deadline_s:
            await self._moved.wait()

    def advance(self, dt_s: float) -> None:
        self.now += dt_s
        self._moved.set()
        self._moved = asyncio.Event()


async def test_the_pair_runs_in_lockstep_on_a_step_clock() -> None:
    clock = StepClock()
    link, vehicle = loopback_pair(clock=clock, uplink=Impairment(latency_s=0.1))
    got = recorder(vehicle)
    vehicle.heartbeat()
    async with link:
        link.send_command(Command(forward=0.0007))
        await asyncio.sleep(0.05)  # real time passes, simulated time does not
        assert got == []
        clock.advance(0.05)
        await asyncio.sleep(0.01)
        assert got == []
        clock.advance(0.05)
        await asyncio.sleep(0.01)
        assert got == [7]
        # a take-off nobody answers times out in simulated time, not real time
        task = asyncio.ensure_future(link.takeoff(timeout=5.0))
        await asyncio.sleep(0)  # the take-off starts: its deadline is 5 s from now
        for _ in range(48):
            clock.advance(0.1)
            await asyncio.sleep(0)
        assert not task.done()  # 4.8 simulated seconds
        clock.advance(0.5)
        await asyncio.sleep(0.01)
        assert task.done()
        with pytest.raises(LinkTimeoutError, match="takeoff not answered"):
            await task


def test_impairments_are_checked() -> None:
    with pytest.raises(ValueError, match="loss"):
        Impairment(loss=1.5)
    with pytest.raises(ValueError, match="latency_s"):
        Impairment(latency_s=-0.1)
