"""When the control tick runs: on a fixed grid, or phase-locked to the camera.

`[runtime] tick` chooses:

- `"deadline"`: tick k is due at t0 + k T, whatever the camera does (a fix waits up to a
  period for the next tick).
- `"camera"`: the tick runs as a new localization result is ready (a `FixReport` from the
  worker thread, or a frame in the mailbox when the tick localizes inline). Locked (the
  last tick took a result), tick k + 1 is meant for N = due_k + T, where due_k is when
  tick k became due (its result's readiness, or its deadline), and runs in
  [N - slew, N + grace]: at N - slew when a result no older than `early` before that is
  ready by then, else at the first result ready in the window, else at N + grace. A tick
  that took no result at all runs the next at N itself (the plain grid) until results
  return, so a camera that stops leaves a 15 Hz loop. Results out of phase move the tick
  by up to `slew` earlier, or `grace` later, a tick until it lands just after them, and
  it then stays there: N counts from the due time, not from when the tick woke, so the
  wake-up's own delay does not push every tick later (it did: ticks 0.6 ms longer than
  T slid behind their fixes until each waited a period for the next one). The PD assumes
  T: every interval is in [T - slew, T + grace] (a tick re-anchored on an older result
  used to come half a period after the last: under bursts of loss the PD, fed ~T/2 steps
  as if they were T, flew into the walls), and short bounds keep them near T under jitter.

Either way a tick has a due time (a result's readiness, or the clock's: its deadline, F,
or the grid time) and a time it was meant for (F, or the grid time): its lateness is
start - due, an overrun is a tick that ends more than one period after it was due, and the
whole periods past the time it was meant for when it starts are skipped, never run in a
burst.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass
from typing import Literal, Protocol

from groundstation.ports import Clock

TickMode = Literal["camera", "deadline"]


@dataclass(frozen=True, slots=True)
class TickSlot:
    """One tick's timing, as the schedule let it start."""

    due_s: float  # when it became due: a result's readiness or, by the clock, its deadline
    skipped: int  # whole periods already past the time it was meant for, when it started
    end_by_s: float  # it overruns if it ends later than this


class TickSchedule(Protocol):
    def ready(self, now_s: float) -> None:
        """A localization result (or a frame to localize inline) has just become ready."""
        ...

    async def next_tick(self) -> TickSlot:
        """Wait until the next tick is to start."""
        ...


class DeadlineSchedule:
    """Tick k at t0 + k T on the clock; results do not move it."""

    def __init__(self, clock: Clock, period_s: float) -> None:
        self._clock, self._period_s = clock, period_s
        self._t0: float | None = None
        self._k = 0

    def ready(self, now_s: float) -> None:
        pass

    async def next_tick(self) -> TickSlot:
        clock, period = self._clock, self._period_s
        if self._t0 is None:
            self._t0 = clock.now_s()
        else:
            self._k += 1
        deadline = self._t0 + self._k * period
        await clock.sleep_until(deadline)
        behind = max(0, math.floor((clock.now_s() - deadline) / period))
        self._k += behind
        return TickSlot(deadline, behind, self._t0 + (self._k + 1) * period)


class CameraSchedule:
    """Ticks phase-locked to the localization results, each T - slew to T + grace apart."""

    def __init__(self, clock: Clock, period_s: float, *, early_s: float, slew_s: float,
                 grace_s: float) -> None:
        self._clock, self._period_s = clock, period_s
        self._early_s, self._slew_s, self._grace_s = early_s, slew_s, grace_s
        self._ready_s: float | None = None  # the newest result not yet taken by a tick
        self._wake: asyncio.Future[None] | None = None  # what a waiting tick awaits
        self._meant_s: float | None = None  # N: one period after the last tick was due
        self._locked = False  # the last tick took a result: the next may move by its bounds

    def ready(self, now_s: float) -> None:
        self._ready_s = now_s
        self._woken()

    async def next_tick(self) -> TickSlot:
        clock, period, meant = self._clock, self._period_s, self._meant_s
        if meant is None:
            start = clock.now_s()
            return self._took(TickSlot(start, 0, start + period))
        floor = meant - (self._slew_s if self._locked else 0.0)
        deadline = meant + (self._grace_s if self._locked else 0.0)
        earliest = floor - self._early_s
        if clock.now_s() < floor:
            await clock.sleep_until(floor)
        if not self._fresh(earliest):
            await self._result_or(deadline, earliest)
        start, ready_s = clock.now_s(), self._ready_s
        due = deadline
        if ready_s is not None and earliest <= ready_s <= deadline:
            due = max(ready_s, floor)
        behind = max(0, math.floor((start - meant) / period))
        return self._took(TickSlot(due, behind, due + period))

    def _fresh(self, earliest_s: float) -> bool:
        return self._ready_s is not None and self._ready_s >= earliest_s

    async def _result_or(self, deadline_s: float, earliest_s: float) -> None:
        """Until a result newer than `earliest_s` is ready, or the clock reaches the deadline:
        one future, woken by either."""
        loop = asyncio.get_running_loop()
        sleeper = asyncio.ensure_future(self._clock.sleep_until(deadline_s))
        sleeper.add_done_callback(lambda _: self._woken())
        try:
            while not self._fresh(earliest_s) and not sleeper.done():
                self._wake = loop.create_future()
                await self._wake
        finally:
            self._wake = None
            sleeper.cancel()

    def _woken(self) -> None:
        if self._wake is not None and not self._wake.done():
            self._wake.set_result(None)

    def _took(self, slot: TickSlot) -> TickSlot:
        """The result this tick takes (if any) sets whether the next may move off the grid;
        the next is meant for one period after this one was due (skipped periods kept)."""
        self._locked, self._ready_s = self._ready_s is not None, None
        self._meant_s = slot.due_s + (slot.skipped + 1) * self._period_s
        return slot


def tick_schedule(mode: TickMode, clock: Clock, period_s: float, *, early_s: float,
                  slew_s: float, grace_s: float) -> TickSchedule:
    if mode == "deadline":
        return DeadlineSchedule(clock, period_s)
    return CameraSchedule(clock, period_s, early_s=early_s, slew_s=slew_s, grace_s=grace_s)
