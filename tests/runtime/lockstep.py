"""Fly a scenario in lockstep through the real runtime and the in-process emulator.

The runtime, the loopback link and the emulator are the product's own; a test may wrap the
link or the localization (`wrap_link`, `wrap_localize`) to inject a fault, and watch each
tick (`on_tick`). Every flight is bounded on the wall clock.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.flight.core import FlightCore
from groundstation.ports import Bus, DroneLink
from groundstation.runtime.camera_feed import camera_feed
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
from groundstation.runtime.flight_loop import FlightRuntime, Localize, TickView, tile_localizer
from groundstation.runtime.records import truth_records
from groundstation.runtime.setup import FlightSetup, load_setup
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.inprocess_link import LockstepEmulator
from tests.support.paths import CONFIGS

DEFAULT_SCENARIO = CONFIGS / "fig14_room.toml"
WALL_LIMIT_S = 120.0


@dataclass
class Flown:
    setup: FlightSetup
    mission: FlightCore
    runtime: FlightRuntime
    emulator: LockstepEmulator
    records: list[dict[str, Any]]

    def events(self, kind: str | None = None) -> list[dict[str, Any]]:
        return [r for r in self.records
                if r["kind"] == "event" and (kind is None or r["event"] == kind)]

    def ticks(self) -> list[dict[str, Any]]:
        return [r for r in self.records if r["kind"] == "tick"]

    def first_event(self, kind: str, contains: str, after_s: float = -1.0) -> float:
        """The time of the first `kind` event whose message contains `contains`."""
        for event in self.events(kind):
            if contains in event["message"] and event["t_s"] > after_s:
                return float(event["t_s"])
        messages = [e["message"] for e in self.events()]
        raise AssertionError(f"no {kind} event with {contains!r} after {after_s}: {messages}")


async def fly_lockstep(
    tmp_path: Path,
    scenario: Path = DEFAULT_SCENARIO,
    *,
    seed: int | None = None,
    runtime: Mapping[str, Any] | None = None,
    mission: Mapping[str, Any] | None = None,
    wrap_link: Callable[[LockstepEmulator], DroneLink] | None = None,
    wrap_localize: Callable[[Localize, LockstepEmulator], Localize] | None = None,
    on_tick: Callable[[TickView, LockstepEmulator], None] | None = None,
    bus: Bus | None = None,
    camera_rate_hz: float = 0.0,
) -> Flown:
    """One lockstep flight; `runtime` and `mission` replace fields of the runtime parameters;
    `camera_rate_hz` > 0 publishes camera shots on `bus`."""
    setup = load_setup(scenario)
    params = setup.runtime
    if mission:
        params = dataclasses.replace(params, mission=dataclasses.replace(params.mission,
                                                                         **mission))
    if runtime:
        params = dataclasses.replace(params, **runtime)
    setup = dataclasses.replace(setup, runtime=params)
    log_path = tmp_path / f"flight-{len(list(tmp_path.glob('flight-*.jsonl')))}.jsonl"
    async with LockstepEmulator(setup.scenario, sim_config_from_scenario(setup.scenario),
                                seed=seed) as emulator:
        localize = tile_localizer(setup.localizer())
        if wrap_localize is not None:
            localize = wrap_localize(localize, emulator)
        with FlightLogWriter(log_path) as writer:
            flight = FlightRuntime(
                setup.scenario,
                link=wrap_link(emulator) if wrap_link is not None else emulator.link,
                clock=emulator.clock, localize=localize, params=params,
                control=setup.control, plant=setup.plant, planner=setup.planner,
                log_writer=writer, inline_localization=True, bus=bus,
                camera=camera_feed(setup.localization, camera_rate_hz),
                on_tick=(None if on_tick is None
                         else lambda view: on_tick(view, emulator)))
            async with asyncio.timeout(WALL_LIMIT_S):
                finished = await flight.run()
    sim = emulator.sim
    truth = truth_records(sim.trajectory(), lambda t: t - finished.start_s, sim.score(),
                          sim.time_s)
    return Flown(setup, finished, flight, emulator, [*read_flight_log(log_path), *truth])
