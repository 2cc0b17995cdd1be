"""A scenario's `[[vehicles]]` flown together in one process (`groundstation fly --fast`).

Each vehicle gets its own ground station, as in its own process: a `FlightRuntime` and its
`FlightCore` on its own link, its mission from `Scenario.for_vehicle`, publishing under its
name. They share one clock (the lockstep fleet's) and one in-process bus (`MemoryBus`), so
each hears the others' `state` and `path` as peers, the same payloads as over zenoh. The
emulator is given (sim_bridge's `LockstepFleet`: the runtime layer imports no sim_bridge).
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from groundstation.errors import InputError
from groundstation.flight.core import FlightCore
from groundstation.flight.tick_io import Phase
from groundstation.ports import Clock, DroneLink
from groundstation.runtime.flight_log import FlightLogWriter
from groundstation.runtime.flight_loop import FlightRuntime, Localize, TickView, tile_localizer
from groundstation.runtime.memory_bus import MemoryBus
from groundstation.runtime.setup import FlightSetup

WALL_LIMIT_S = 3600.0  # a fleet flight that takes longer on the wall clock is stuck


class FleetEmulator(Protocol):
    """Vehicles on one clock: a link each, by name, and the fleet's truth score."""

    @property
    def clock(self) -> Clock: ...
    @property
    def links(self) -> Mapping[str, DroneLink]: ...
    def score(self) -> dict[str, Any]: ...


@dataclass(frozen=True, slots=True)
class VehicleFlight:
    name: str
    core: FlightCore
    arrived_t_s: float | None  # since its flight started: when it reached its goal

    def summary(self) -> dict[str, Any]:
        s = self.core.summary()
        return {"vehicle": self.name, "outcome": s.outcome, "reached": s.reached,
                "arrived_t_s": None if self.arrived_t_s is None else round(self.arrived_t_s, 3),
                "replans": s.replans, "paths": len(self.core.navigator.paths)}


async def fly_fleet(setup: FlightSetup, emulator: FleetEmulator, *, out: Path | None = None,
                    on_tick: Callable[[str, TickView], None] | None = None,
                    bus: MemoryBus | None = None,
                    localize_for: Callable[[str], Localize] | None = None,
                    ) -> list[VehicleFlight]:
    """Fly every vehicle of `setup.scenario` to its mission's end, on `bus` (by default a
    new `MemoryBus`); logs in `out`/<name>/; `on_tick` sees each vehicle's ticks;
    `localize_for(name)` localizes that vehicle's frames (by default the floor's tiles)."""
    scenario = setup.scenario
    bus = bus if bus is not None else MemoryBus(emulator.clock.now_s)
    arrived: dict[str, float] = {}
    runtimes: list[FlightRuntime] = []
    writers: list[FlightLogWriter] = []

    def watch(name: str) -> Callable[[TickView], None]:
        def tick(view: TickView) -> None:
            if view.phase is Phase.HOVER and name not in arrived:
                arrived[name] = view.t_s
            if on_tick is not None:
                on_tick(name, view)
        return tick

    for spec in scenario.vehicles:
        writer = None
        if out is not None:
            (out / spec.name).mkdir(parents=True, exist_ok=True)
            writer = FlightLogWriter(out / spec.name / "flight.jsonl")
            writers.append(writer)
        runtimes.append(FlightRuntime(
            scenario.for_vehicle(spec), link=emulator.links[spec.name], clock=emulator.clock,
            localize=(tile_localizer(setup.localizer()) if localize_for is None
                      else localize_for(spec.name)),
            params=dataclasses.replace(setup.runtime, vehicle=spec.name),
            control=setup.control, plant=setup.plant, planner=setup.planner, bus=bus,
            log_writer=writer, inline_localization=True, on_tick=watch(spec.name),
            wall_limits=False,  # ten vehicles in lockstep run slower than real time
            header={"mode": "lockstep", "fleet": [v.name for v in scenario.vehicles]}))
    try:
        async with asyncio.timeout(WALL_LIMIT_S):
            cores = await asyncio.gather(*(r.run() for r in runtimes))
    finally:
        for writer in writers:
            writer.close()
    return [VehicleFlight(spec.name, core, arrived.get(spec.name))
            for spec, core in zip(scenario.vehicles, cores, strict=True)]


def vehicle_setup(setup: FlightSetup, name: str) -> FlightSetup:
    """`setup` as vehicle `name` of its scenario's `[[vehicles]]` flies it: its start and
    goal, and its name on the bus (`fly --vehicle NAME`)."""
    specs = {v.name: v for v in setup.scenario.vehicles}
    if name not in specs:
        listed = ", ".join(specs) if specs else "none"
        raise InputError(f"--vehicle {name!r}: not among {setup.scenario.source}'s "
                         f"[[vehicles]] ({listed})")
    return dataclasses.replace(setup, scenario=setup.scenario.for_vehicle(specs[name]),
                               runtime=dataclasses.replace(setup.runtime, vehicle=name))


def fleet_summary(flights: Sequence[VehicleFlight], score: Mapping[str, Any]) -> dict[str, Any]:
    """Each vehicle's flight beside its truth, and the fleet's collisions and separation."""
    truths = {s["vehicle"]: s for s in score["vehicles"]}
    return {
        "vehicles": [{**f.summary(), "collisions": truths[f.name]["collisions"],
                      "collided_with": truths[f.name]["collided_with"]} for f in flights],
        "reached": sum(f.core.reached for f in flights),
        **{key: score[key] for key in ("collisions", "vehicle_collisions",
                                       "obstacle_collisions", "min_vehicle_separation_m")},
    }


def format_fleet_summary(summary: Mapping[str, Any]) -> str:
    lines = [f"{v['vehicle']}: {v['outcome']}, arrived at "
             f"{'-' if v['arrived_t_s'] is None else format(v['arrived_t_s'], '.1f')} s, "
             f"{v['paths']} paths, {v['collisions']} collisions" for v in summary["vehicles"]]
    separation = summary["min_vehicle_separation_m"]
    lines.append(f"fleet: {summary['reached']}/{len(summary['vehicles'])} reached, "
                 f"{summary['vehicle_collisions']} vehicle and {summary['obstacle_collisions']}"
                 f" obstacle collisions, min separation "
                 f"{'-' if separation is None else format(separation, '.2f')} m")
    return "\n".join(lines)
