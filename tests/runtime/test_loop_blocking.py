"""No coroutine blocks the event loop during a real-time flight (ARCHITECTURE.md's guard).

The default room is flown as `groundstation fly` flies it without `--link`: the emulator in
this process on real 127.0.0.1 sockets, the ground station's MAVLink adapter over UDP, tile
localization in its worker thread, in real time, inside `loop_guard`: no callback may hold
the loop for longer than one control period (66.7 ms), since that makes the next tick late.
The emulator runs on an event loop of its own, in a thread, so that the flight's loop runs
the ground station's callbacks only: the emulator's own steps reach 0.3-1 s when a floor
texture level is first built, and 0.1 s when it catches up after a wait the machine
stretched, and say nothing of the ground station.

Measured on the shared 2-core machine: the worst callback 27 ms at load 0.9 (34 ms at load
3, the emulator then in the same loop), the flight's own task at the start and while it
re-plans (the planner runs in the tick, by design), then the MJPEG camera reads, up to
29 ms. The guard itself is proven at 20 ms on a coroutine that calls `time.sleep(0.05)`.
"""

from __future__ import annotations

import asyncio
import contextlib
import queue
import threading
import time
from collections.abc import AsyncIterator

import pytest

from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import MavlinkParams
from groundstation.link.waiting import EventLoopClock
from groundstation.runtime.flight_loop import FlightRuntime, tile_localizer
from groundstation.runtime.setup import load_setup
from groundstation.scenario import Scenario
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.inprocess_link import RealtimeEmulator
from tests.support.loop_guard import LoopBlockedError, loop_guard
from tests.support.paths import CONFIGS

PROOF_THRESHOLD_S = 0.020
EMULATOR_START_S = 30.0


async def _blocking_step() -> None:
    await asyncio.sleep(0.005)
    time.sleep(0.05)  # the mistake the guard is for


async def test_the_guard_reports_a_coroutine_that_sleeps_on_the_loop() -> None:
    with pytest.raises(LoopBlockedError, match=r"_blocking_step") as raised:
        async with loop_guard(PROOF_THRESHOLD_S) as watch:
            await asyncio.create_task(_blocking_step())
    assert watch.worst_gap_s >= 0.045, raised.value
    assert "held over 20 ms by 1 callback(s)" in str(raised.value)


async def test_the_watchdog_alone_reports_it_too() -> None:
    with pytest.raises(LoopBlockedError, match=r"held for \d+\.\d ms"):
        async with loop_guard(PROOF_THRESHOLD_S, name_culprits=False):
            await asyncio.create_task(_blocking_step())


async def test_the_guard_passes_a_loop_that_only_awaits() -> None:
    # 0.1 s: a process the machine does not schedule for 20 ms is no block of the loop's.
    async with loop_guard(0.1) as watch:
        for _ in range(30):
            await asyncio.sleep(0.002)
    assert watch.wakeups > 20 and watch.slow_callbacks == []


Started = tuple[str, asyncio.AbstractEventLoop, asyncio.Event]


@contextlib.asynccontextmanager
async def emulator_thread(scenario: Scenario) -> AsyncIterator[str]:
    """The in-process emulator on an event loop of its own, in a thread; its MAVLink URI."""
    started: queue.Queue[Started | BaseException] = queue.Queue()

    async def serve() -> None:
        stop = asyncio.Event()
        async with RealtimeEmulator(scenario, sim_config_from_scenario(scenario)) as emulator:
            started.put((emulator.uri, asyncio.get_running_loop(), stop))
            await stop.wait()

    def run() -> None:
        try:
            asyncio.run(serve())
        except BaseException as exc:  # handed to the test (a failed start)
            started.put(exc)

    thread = threading.Thread(target=run, name="emulator")
    thread.start()
    first = await asyncio.to_thread(started.get, timeout=EMULATOR_START_S)
    if isinstance(first, BaseException):
        raise first
    uri, loop, stop = first
    try:
        yield uri
    finally:
        loop.call_soon_threadsafe(stop.set)
        await asyncio.to_thread(thread.join, EMULATOR_START_S)


@pytest.mark.realtime
async def test_a_real_time_flight_never_blocks_the_loop() -> None:
    setup = load_setup(CONFIGS / "fig14_room.toml")
    scenario = setup.scenario
    async with emulator_thread(scenario) as uri:
        link = MavlinkUdpLink.from_uri(uri, MavlinkParams(
            connect_timeout_s=setup.runtime.connect_timeout_s,
            link_loss_s=setup.runtime.link_loss_s,
            takeoff_altitude_m=scenario.mission.altitude_m))
        flight = FlightRuntime(scenario, link=link, clock=EventLoopClock(),
                               localize=tile_localizer(setup.localizer()), params=setup.runtime,
                               control=setup.control, plant=setup.plant, planner=setup.planner)
        async with loop_guard(setup.control.loop_period_s) as watch:
            mission = await flight.run()
    print(f"worst event-loop gap {watch.worst_gap_s * 1e3:.1f} ms")  # shown with -s
    assert mission.outcome == "reached"
