"""A scenario's `[[vehicles]]` in lockstep, in one process: what `groundstation fly --fast`
assembles for a fleet.

One `Fleet` (every vehicle in one `World`), one `Runner` over it and one `LockstepTime`: each
vehicle gets its own loopback pair (`groundstation.link.loopback`), its vehicle end played by
a `SimVehicle` of its `SimDrone`, as `LockstepEmulator` does for one. The ground stations fly
the link ends on the one clock, so the same seed gives the same fleet flight.
"""

from __future__ import annotations

import asyncio
import math
from types import TracebackType
from typing import Any, Self

from groundstation.link.loopback import LoopbackLink, LoopbackParams, loopback_pair
from groundstation.scenario import Scenario
from sim_bridge.config import SimConfig
from sim_bridge.fleet import FLEET_SCORE_SCHEMA, Fleet
from sim_bridge.inprocess_link import LockstepTime, SimVehicle, stop_tasks
from sim_bridge.runner import Runner


class LockstepFleet:
    """`async with LockstepFleet(scenario, config) as fleet:` then fly `fleet.links[name]`
    on `fleet.clock`, one ground station per vehicle."""

    def __init__(self, scenario: Scenario, config: SimConfig, *, seed: int | None = None,
                 link_params: LoopbackParams | None = None) -> None:
        self.fleet = Fleet(scenario, config, seed=seed)
        self.runner = Runner(self.fleet)
        self.clock = LockstepTime(self.runner)
        self.links: dict[str, LoopbackLink] = {}
        self.vehicles: list[SimVehicle] = []
        for spec, drone in zip(scenario.vehicles, self.fleet.drones, strict=True):
            link, end = loopback_pair(clock=self.clock, seed=drone.seed,
                                      params=link_params or LoopbackParams())
            self.links[spec.name] = link
            vehicle = SimVehicle(drone, end)
            self.vehicles.append(vehicle)
            self.runner.add(vehicle)
        self._tasks: list[asyncio.Task[None]] = []

    async def __aenter__(self) -> Self:
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self.clock.run(), name="lockstep-clock"),
                       *(loop.create_task(v.serve_requests(), name=f"sim-requests-{name}")
                         for name, v in zip(self.links, self.vehicles, strict=True))]
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await stop_tasks(self._tasks, failing=exc is not None)

    def score(self) -> dict[str, Any]:
        """The fleet's truth (`sim_bridge.fleet_score/1`, as the emulator prints it): each
        vehicle's score, and the collisions between vehicles and with the room, and the least
        centre-to-centre separation of two airborne vehicles."""
        drones = self.fleet.drones
        scores = [d.score() for d in drones]
        vehicle_hits = sum(1 for d in drones for c in d.truth.collisions
                           if c.surface.startswith("vehicle "))
        collisions = sum(len(d.truth.collisions) for d in drones)
        least = min(d.truth.min_vehicle_separation_m for d in drones)
        return {"schema": FLEET_SCORE_SCHEMA, "scenario": self.fleet.scenario.name,
                "sim_time_s": round(self.fleet.time_s, 6),
                "reached_goal": sum(bool(s["reached_goal"]) for s in scores),
                "collisions": collisions,
                "vehicle_collisions": (vehicle_hits + 1) // 2,  # each meeting counted by both
                "obstacle_collisions": collisions - vehicle_hits,
                "min_vehicle_separation_m": least if math.isfinite(least) else None,
                "vehicles": scores}
