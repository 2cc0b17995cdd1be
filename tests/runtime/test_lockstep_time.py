"""The lockstep clock: sleepers wake at their virtual deadlines, in order, with the emulator
stepped to each; virtual seconds cost far less than real ones; a failing emulator wakes
every sleeper with the failure instead of leaving it waiting."""

from __future__ import annotations

import asyncio
import time

import pytest

from groundstation.scenario import load_scenario
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.inprocess_link import LockstepEmulator
from tests.support.paths import CONFIGS


def emulator() -> LockstepEmulator:
    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    return LockstepEmulator(scenario, sim_config_from_scenario(scenario))


async def test_sleepers_wake_in_order_at_their_virtual_time() -> None:
    async with emulator() as emu:
        woke: list[tuple[float, float, float]] = []

        async def sleeper(deadline_s: float) -> None:
            await emu.clock.sleep_until(deadline_s)
            woke.append((deadline_s, emu.clock.now_s(), emu.sim.time_s))

        began = time.monotonic()
        cancelled = asyncio.ensure_future(emu.clock.sleep_until(3.0))
        await asyncio.sleep(0)
        cancelled.cancel()
        await asyncio.gather(sleeper(5.0), sleeper(1.0), sleeper(2.5))
        assert [w[0] for w in woke] == [1.0, 2.5, 5.0]
        for deadline, now, sim_time in woke:
            assert now == deadline and deadline - 0.005 < sim_time <= deadline
        assert time.monotonic() - began < 3.0
        # The emulator published its telemetry at 30 Hz on the way (t = 0 .. 5 s).
        assert emu.vehicle.vehicle.downlink.counters.sent >= 151


async def test_a_failing_emulator_fails_the_sleepers() -> None:
    class Broken:
        def next_due_s(self) -> float:
            return 0.5

        def pump(self, t_s: float) -> None:
            raise RuntimeError("broken adapter")

    emu = emulator()
    emu.runner.add(Broken())
    with pytest.raises(RuntimeError, match="broken adapter"):
        async with emu:  # the failure reaches the sleeper, and leaving says it again
            with pytest.raises(RuntimeError, match="broken adapter"):
                await asyncio.wait_for(emu.clock.sleep_until(2.0), 5.0)
