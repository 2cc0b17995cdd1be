"""The AR.Drone emulator in the test's own event loop, in real time, on free loopback ports.

`running_emulator` builds a `SimDrone` from a scenario file (fig14_room by default, with an
optional extra `[sim]` table), puts the AR.Drone endpoint on any free ports and follows the
wall clock; `uri()` is the ground station's way there. `TruthLog` records the true state at
every physics step, keyed by the step, so what the drone reported can be checked against
what it was.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlencode

from groundstation.link.ardrone.params import ArdroneParams
from groundstation.scenario import load_scenario
from groundstation.types import Command
from sim_bridge.ardrone.endpoint import ArdroneEndpoint, open_ardrone
from sim_bridge.ardrone.firmware import ArdroneEmulatorParams, ArdroneVehicle
from sim_bridge.clock import RealTimeClock
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import SimDrone, VehiclePhase
from sim_bridge.runner import Runner
from tests.support.paths import CONFIGS

FIG14 = CONFIGS / "fig14_room.toml"

# Quick to give up, so that a failing test fails fast; the adapter's defaults are longer.
TEST_LINK = ArdroneParams(connect_timeout_s=4.0, link_loss_s=1.0, video_read_timeout_s=1.0,
                          video_reconnect_delay_s=0.2, video_connect_timeout_s=1.0)


def same(a: Command, b: Command, tolerance: float = 1e-6) -> bool:
    """Equal but for the float32 rounding of PCMD's arguments."""
    return all(abs(x - y) <= tolerance for x, y in zip(
        (a.forward, a.left, a.up, a.yaw_ccw), (b.forward, b.left, b.up, b.yaw_ccw), strict=True))


# Read state through functions: mypy would otherwise keep an attribute narrowed by one
# assertion across the steps that change it.
def com_lost(vehicle: ArdroneVehicle) -> bool:
    return vehicle.com_lost


def in_emergency(vehicle: ArdroneVehicle) -> bool:
    return vehicle.emergency


def scenario_file(tmp_path: Path, sim_table: str = "", base: Path = FIG14) -> Path:
    """`base` with `sim_table` (raw TOML, a [sim] table and sub-tables) appended."""
    if not sim_table:
        return base
    path = tmp_path / f"{base.stem}_test.toml"
    path.write_text(base.read_text(encoding="utf-8") + "\n" + sim_table, encoding="utf-8")
    return path


@dataclass(frozen=True, slots=True)
class TruthRecord:
    t_s: float
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    v_forward_mps: float
    v_left_mps: float
    vz_mps: float
    battery_pct: float
    phase: VehiclePhase


@dataclass
class TruthLog:
    """A `Scheduled` adapter: the true state after every physics step."""

    sim: SimDrone
    records: dict[int, TruthRecord] = field(default_factory=dict)
    _next_step: int = 0

    def next_due_s(self) -> float:
        return self._next_step * self.sim.dt_s

    def pump(self, t_s: float) -> None:
        sim, state = self.sim, self.sim.state
        step = round(sim.time_s / sim.dt_s)
        self._next_step = step + 1
        self.records[step] = TruthRecord(
            sim.time_s, state.pose.x_m, state.pose.y_m, state.pose.z_m, state.pose.yaw_rad,
            state.v_forward_mps, state.v_left_mps, state.vz_mps, sim.battery.remaining_pct,
            sim.phase)

    def at(self, t_s: float) -> TruthRecord:
        """The record of the step at sim time t_s."""
        return self.records[round(t_s / self.sim.dt_s)]

    def around(self, t_s: float, before_s: float) -> list[TruthRecord]:
        """Records from t_s - before_s to t_s (sim time)."""
        first = math.floor((t_s - before_s) / self.sim.dt_s)
        last = math.ceil(t_s / self.sim.dt_s)
        return [self.records[k] for k in range(first, last + 1) if k in self.records]


@dataclass
class RunningEmulator:
    sim: SimDrone
    runner: Runner
    clock: RealTimeClock
    endpoint: ArdroneEndpoint
    truth: TruthLog

    @property
    def ports(self) -> tuple[int, int, int]:
        return self.endpoint.ports

    def uri(self, **query: object) -> str:
        """The ground station's URI for this emulator (explicit ports), plus `query`."""
        at, navdata, video = self.ports
        keys = {"at_port": at, "navdata_port": navdata, "video_port": video, **query}
        return "ardrone://127.0.0.1?" + urlencode(keys)

    def sim_time_s(self, loop_time_s: float) -> float:
        """The emulator's time at an event-loop time (the RealTimeClock's offset)."""
        return loop_time_s - (asyncio.get_running_loop().time() - self.clock.now_s())


@contextlib.asynccontextmanager
async def running_emulator(
    scenario: Path = FIG14,
    *,
    seed: int = 1,
    params: ArdroneEmulatorParams | None = None,
) -> AsyncIterator[RunningEmulator]:
    loaded = load_scenario(scenario)
    sim = SimDrone(loaded, sim_config_from_scenario(loaded), seed=seed)
    runner = Runner(sim)
    endpoint = await open_ardrone(sim, host="127.0.0.1", port_base=0, now=runner.sync,
                                  params=params)
    truth = TruthLog(sim)
    runner.add(endpoint)
    runner.add(truth)
    clock = RealTimeClock()
    stop = asyncio.Event()
    task = asyncio.create_task(runner.run_realtime(clock, stop, stop_at_mission_end=False))
    try:
        yield RunningEmulator(sim, runner, clock, endpoint, truth)
    finally:
        stop.set()
        await task
        endpoint.close()
