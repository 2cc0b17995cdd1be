"""Drives the simulated drone (or a fleet of them in one room) and its adapters (MAVLink
endpoint, camera server, truth publisher) in one time order, from either clock.

Each adapter is `Scheduled`: it says when it next has work (`next_due_s`) and does all work
due up to a time when `pump(t_s)` is called. `advance_to(t)` steps the physics to each due
time in turn and pumps what is due there, so a message stamped t describes the drone at t,
whether the caller is the wall clock or a lockstep test.
"""

from __future__ import annotations

import asyncio
import math
from typing import Protocol

from sim_bridge.clock import LockstepClock, RealTimeClock
from sim_bridge.drone import SimDrone
from sim_bridge.fleet import Fleet

MAX_IDLE_S = 0.05  # real time: wake at least this often (failsafes run on sim time)
LATE_S = 0.02  # real time: a wake-up later than this is counted
TIME_EPS_S = 1e-9  # due times within this of "now" are due (sums of periods round)


class Scheduled(Protocol):
    def next_due_s(self) -> float: ...

    def pump(self, t_s: float) -> None: ...


class Runner:
    """The emulator's one timeline."""

    def __init__(self, sim: SimDrone | Fleet) -> None:
        self.sim = sim
        self._adapters: list[Scheduled] = []
        self._clock: RealTimeClock | LockstepClock | None = None
        self.late_wakeups = 0
        self.max_lateness_s = 0.0

    def add(self, adapter: Scheduled) -> None:
        self._adapters.append(adapter)

    def next_due_s(self) -> float:
        return min((a.next_due_s() for a in self._adapters), default=math.inf)

    def advance_to(self, t_s: float) -> None:
        """Step the world to t_s, pumping each adapter at each of its due times on the way."""
        while True:
            due = self.next_due_s()
            if due > t_s + TIME_EPS_S:
                break
            due = min(due, t_s)
            self.sim.step_to(due)
            for adapter in self._adapters:
                if adapter.next_due_s() <= due + TIME_EPS_S:
                    adapter.pump(due)
        self.sim.step_to(t_s)

    def now_s(self) -> float:
        """The clock's time (the sim's own when no clock drives it)."""
        return self.sim.time_s if self._clock is None else self._clock.now_s()

    def sync(self) -> float:
        """Bring the world up to the clock's present and return it (before handling input)."""
        now = self.now_s()
        if now > self.sim.time_s:
            self.advance_to(now)
        return now

    def use_lockstep(self, clock: LockstepClock) -> None:
        """Let `clock.advance_to` drive this runner."""
        self._clock = clock
        clock.subscribe(self.advance_to)

    async def run_realtime(
        self,
        clock: RealTimeClock,
        stop: asyncio.Event,
        *,
        until_s: float = math.inf,
        stop_at_mission_end: bool = True,
    ) -> None:
        """Follow the wall clock until `stop` is set, `until_s` or (optionally) the mission end."""
        self._clock = clock
        while not stop.is_set():
            deadline = min(self.next_due_s(), until_s, clock.now_s() + MAX_IDLE_S)
            await clock.sleep_until(deadline)
            now = clock.now_s()
            lateness = now - deadline
            self.max_lateness_s = max(self.max_lateness_s, lateness)
            if lateness > LATE_S:
                self.late_wakeups += 1
            self.advance_to(now)
            if now >= until_s or (stop_at_mission_end and self.sim.mission_complete):
                return

    async def run_lockstep(
        self,
        clock: LockstepClock,
        stop: asyncio.Event,
        *,
        until_s: float,
        stop_at_mission_end: bool = True,
    ) -> None:
        """Free-run the virtual clock one physics step at a time, yielding to the event loop
        between steps so datagrams that arrive are handled at the current virtual time."""
        self.use_lockstep(clock)
        k = round(clock.now_s() / self.sim.dt_s)
        while not stop.is_set() and clock.now_s() < until_s:
            k += 1  # whole steps: k * dt, never a sum of rounded periods
            clock.advance_to(min(until_s, k * self.sim.dt_s))
            if stop_at_mission_end and self.sim.mission_complete:
                return
            await asyncio.sleep(0)
