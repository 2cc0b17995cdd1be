"""Several simulated vehicles in one room, on one timeline (a scenario's `[[vehicles]]`).

Every vehicle is a `SimDrone` flying the scenario as `Scenario.for_vehicle` gives it (its own
start and goal), with the `[sim]` table's parameters under its own name and MAVLink system id,
and all share one `World`: each places its disc there after every physics step, so the others'
range sensors see it and their truth counts a collision with it. `Fleet.step_to` steps them
all one physics step at a time, in file order, so no vehicle is ever more than a step ahead of
another; a `Runner` drives a fleet as it drives one drone.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

from sim_bridge.config import SimConfig
from sim_bridge.drone import SimDrone
from sim_bridge.world import World

if TYPE_CHECKING:
    from groundstation.scenario import Scenario, VehicleSpec

FLEET_SCORE_SCHEMA = "sim_bridge.fleet_score/1"


def vehicle_config(config: SimConfig, vehicle: VehicleSpec, index: int) -> SimConfig:
    """The `[sim]` parameters as vehicle `index` (file order) has them: its name, its system
    id (default index + 1) and its autopilot personality (default `[sim.mavlink]`'s)."""
    mavlink = config.mavlink
    if vehicle.autopilot is not None:
        mavlink = replace(mavlink, autopilot=vehicle.autopilot)
    system_id = vehicle.system_id if vehicle.system_id is not None else index + 1
    return replace(config, vehicle=vehicle.name, system_id=system_id, mavlink=mavlink)


class Fleet:
    """The vehicles of one scenario in one shared room."""

    def __init__(
        self, scenario: Scenario, config: SimConfig, *, seed: int | None = None,
        camera: bool = True,
    ) -> None:
        if not scenario.vehicles:
            raise ValueError("a fleet needs a scenario with [[vehicles]]")
        self.scenario = scenario
        self.seed = config.seed if seed is None else seed
        self.world = World.from_scenario(scenario)
        # Seeds seed, seed + 1, ...: each vehicle its own noise, the fleet still reproducible.
        self.drones = [
            SimDrone(scenario.for_vehicle(v), vehicle_config(config, v, i), seed=self.seed + i,
                     camera=camera, world=self.world, solid=v.solid)
            for i, v in enumerate(scenario.vehicles)
        ]
        self.dt_s = self.drones[0].dt_s

    @property
    def time_s(self) -> float:
        return self.drones[0].time_s

    def step_to(self, t_s: float) -> None:
        """Advance every vehicle to the last step boundary at or before t_s, step by step."""
        target = math.floor(t_s / self.dt_s + 1e-9)
        k = round(self.time_s / self.dt_s)
        while k < target:
            k += 1
            for drone in self.drones:
                drone.step_to(k * self.dt_s)

    @property
    def mission_complete(self) -> bool:
        """Every vehicle's mission is over (each landed and disarmed after its flight)."""
        return all(d.mission_complete for d in self.drones)
