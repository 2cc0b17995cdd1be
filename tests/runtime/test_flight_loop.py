"""The asyncio loop itself: absolute deadlines and overruns in real time, and a drone that is
never left on its last command when the loop fails or is cancelled."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

import numpy as np
import pytest

from groundstation.control.params import ControlParams
from groundstation.control.plant import PlantParams
from groundstation.flight.params import MissionParams
from groundstation.link.loopback import LoopbackVehicle, loopback_pair
from groundstation.link.waiting import EventLoopClock
from groundstation.localization.fix import Fix
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
from groundstation.runtime.flight_loop import FlightRuntime, TickView
from groundstation.runtime.params import RuntimeParams
from groundstation.runtime.tick_schedule import TickMode
from groundstation.scenario import load_scenario
from groundstation.types import HOVER, CameraFrame, FlightState, Telemetry
from sim_bridge.inprocess_link import LockstepEmulator
from tests.runtime.lockstep import fly_lockstep
from tests.support.paths import CONFIGS


async def ground_vehicle(vehicle: LoopbackVehicle, clock: EventLoopClock) -> None:
    """A vehicle on the ground with a flat battery (the checks never pass): telemetry and
    camera frames at 30 Hz, on absolute deadlines."""
    image = np.zeros((240, 320, 3), dtype=np.uint8)
    start = clock.now_s()
    for k in range(10**6):
        await clock.sleep_until(start + k / 30)
        now = clock.now_s()
        vehicle.publish_telemetry(Telemetry(now, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0,
                                            False, FlightState.LANDED))
        vehicle.publish_frame(CameraFrame(image, now, now, k))


@pytest.mark.parametrize("tick", ["deadline", "camera"])
async def test_ticks_keep_their_absolute_deadlines_and_count_overruns(tmp_path: Path,
                                                                     tick: TickMode) -> None:
    """Either schedule counts overruns and skips (docs/runtime.md: against each tick's own
    due time); the grid ("deadline") keeps every tick on t0 + k T."""
    clock = EventLoopClock()
    link, vehicle = loopback_pair(clock=clock)
    calls = [0]

    def slow_localize(frame: CameraFrame, telemetry: Telemetry | None) -> Fix | None:
        calls[0] += 1
        if calls[0] % 10 == 0:
            time.sleep(0.15)  # over two ticks long: this one overruns, the next is skipped
        return None

    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    params = RuntimeParams(tick=tick, mission=MissionParams(checks_timeout_s=2.0))
    driver = asyncio.ensure_future(ground_vehicle(vehicle, clock))
    try:
        with FlightLogWriter(tmp_path / "loop.jsonl") as writer:
            runtime = FlightRuntime(scenario, link=link, clock=clock, localize=slow_localize,
                                    params=params, control=ControlParams(),
                                    plant=PlantParams(), planner=scenario.planner,
                                    log_writer=writer, inline_localization=True)
            async with asyncio.timeout(10):
                mission = await runtime.run()
    finally:
        driver.cancel()
    assert mission.outcome == "checks_failed"
    ticks = [r for r in read_flight_log(tmp_path / "loop.jsonl") if r["kind"] == "tick"]
    period = 1 / 15
    assert 20 <= len(ticks) <= 32  # 2 s of ticks, less the skipped ones
    overran = [t for t in ticks if t["timing"]["overrun"]]
    assert len(overran) == runtime.stats.overruns >= 2
    assert sum(t["timing"]["skipped"] for t in ticks) == runtime.skipped_ticks >= 2
    # Every tick started on the grid t0 + k T (never a sleep of one period after the last).
    for record in ticks if tick == "deadline" else []:
        k = round(record["t_s"] / period)
        assert record["t_s"] - k * period < 0.03 or record["timing"]["lateness_ms"] > 30
    on_time = [t["timing"]["lateness_ms"] for t in ticks if not t["timing"]["skipped"]]
    assert float(np.median(on_time)) < 10.0


async def test_a_failing_loop_hovers_and_lands_the_drone_before_raising(tmp_path: Path) -> None:
    seen: list[LockstepEmulator] = []

    def fail(view: TickView, emu: LockstepEmulator) -> None:
        seen.append(emu)
        if view.phase == "follow" and view.t_s > 6.0:
            raise RuntimeError("a bug in a tick")

    with pytest.raises(RuntimeError, match="a bug in a tick"):
        await fly_lockstep(tmp_path, on_tick=fail)
    emu = seen[-1]
    sim = emu.sim
    assert sim.phase.value == "landed" and not sim.armed
    assert any(e.kind == "landing" for e in sim.events)
    assert emu.vehicle.vehicle.last_command == HOVER
    flying = [p for p in sim.trajectory() if p.z_m > 0.5]
    assert math.hypot(flying[-1].x_m - flying[0].x_m, flying[-1].y_m - flying[0].y_m) > 0.5


async def test_a_cancelled_flight_lands_the_drone(tmp_path: Path) -> None:
    seen: list[LockstepEmulator] = []
    task: list[asyncio.Task[object]] = []

    def interrupt(view: TickView, emu: LockstepEmulator) -> None:
        seen.append(emu)
        if view.phase == "follow" and view.t_s > 6.0 and not task[0].cancelling():
            task[0].cancel()  # what Ctrl-C does to asyncio.run's main task

    task.append(asyncio.ensure_future(fly_lockstep(tmp_path, on_tick=interrupt)))
    with pytest.raises(asyncio.CancelledError):
        await task[0]
    sim = seen[-1].sim
    assert sim.phase.value == "landed" and sim.score()["collisions"] == 0
