"""The in-process emulator in lockstep: frames handed over grey and rendered only when read;
time moves on once every woken task has run, however long the chain of wake-ups, and even
past a task that never parks."""

from __future__ import annotations

import asyncio

import numpy as np

from groundstation.scenario import load_scenario
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.inprocess_link import SETTLE_YIELDS, LockstepEmulator
from tests.support.paths import CONFIGS


def emulator() -> LockstepEmulator:
    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    return LockstepEmulator(scenario, sim_config_from_scenario(scenario))


async def test_frames_are_grey_and_rendered_only_when_read() -> None:
    async with emulator() as emu, emu.link as link:
        camera = emu.sim.camera
        assert camera is not None
        frames = link.frames()
        await emu.clock.sleep_until(1.0)
        assert emu.vehicle.frames_published >= 30 and camera.rendered == 0
        frame = await anext(frames)
        image = frame.image
        assert image is not None and image.shape == (240, 320) and image.dtype == np.uint8
        assert camera.rendered == 1


async def test_a_chain_of_wake_ups_runs_before_time_moves_on() -> None:
    async with emulator() as emu:
        relays = [asyncio.Event() for _ in range(SETTLE_YIELDS - 2)]
        seen: list[float] = []

        async def relay(i: int) -> None:
            await relays[i].wait()
            seen.append(emu.clock.now_s())
            if i + 1 < len(relays):
                relays[i + 1].set()  # woken one loop round after the one before

        tasks = [asyncio.create_task(relay(i)) for i in range(len(relays))]
        await emu.clock.sleep_until(1.0)
        relays[0].set()
        await emu.clock.sleep_until(2.0)
        await asyncio.gather(*tasks)
        assert seen == [1.0] * len(relays)


async def test_time_moves_past_a_task_that_never_parks() -> None:
    async def spin() -> None:
        while True:
            await asyncio.sleep(0)

    async with emulator() as emu:
        spinner = asyncio.create_task(spin())
        try:
            await asyncio.wait_for(emu.clock.sleep_until(0.5), 10.0)
            assert emu.clock.now_s() == 0.5
        finally:
            spinner.cancel()
