"""When the control tick runs: on a fixed grid, or phase-locked to the camera.

`[runtime] tick` chooses:

- `"deadline"`: tick k is due at t0 + k T, whatever the camera does (a fix waits up to a
  period for the next tick).
- `"camera"` (the default): the tick runs when a new localization result is ready (a
  `FixReport` from the worker thread, or a frame in the mailbox when the tick localizes
  inline), within a window around one period after the newest result: the tick is due at
  nominal N = r + T, where r is when the newest result the last tick took was ready, and
  runs at the first result ready in [N - early, N + grace], or at N + grace (its fallback)
  when none is. A tick that took no result at all starts the plain grid again (the next is
  due one period after it, with no grace) until results return, so a camera that stops
  leaves a 15 Hz loop. The PD still assumes T: the window only shifts a tick by a few ms.

Either way a tick has a due time (a result's readiness, or its deadline when it came by the
clock: N + grace, or the grid time) and a time it was meant for (N, or the grid time): its
lateness is start - due, an overrun is a tick that ends more than one period after it was
due, and the whole periods past the time it was meant for when it starts are skipped,
never run in a burst.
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
    """Ticks phase-locked to the localization results, the grid as the fallback."""

    def __init__(self, clock: Clock, period_s: float, *, early_s: float,
                 grace_s: float) -> None:
        self._clock, self._period_s = clock, period_s
        self._early_s, self._grace_s = early_s, grace_s
        self._ready_s: float | None = None  # the newest result not yet taken by a tick
        self._wake: asyncio.Future[None] | None = None  # what a waiting tick awaits
        self._nominal_s: float | None = None  # the next tick's N (None: the first, at once)
        self._locked = False  # the last tick took a result: the next may wait its grace

    def ready(self, now_s: float) -> None:
        self._ready_s = now_s
        self._woken()

    async def next_tick(self) -> TickSlot:
        clock, period = self._clock, self._period_s
        if self._nominal_s is None:
            start = clock.now_s()
            return self._took(start, TickSlot(start, 0, start + period), start)
        earliest = self._nominal_s - self._early_s
        deadline = self._nominal_s + (self._grace_s if self._locked else 0.0)
        if not self._fresh(earliest):  # (no wake-up at `earliest`: lockstep would advance)
            await self._result_or(deadline, earliest)
        start = clock.now_s()
        ready_s = self._ready_s
        fresh = ready_s is not None and ready_s >= earliest
        due = ready_s if fresh and ready_s is not None and ready_s <= deadline else deadline
        behind = max(0, math.floor((start - self._nominal_s) / period))
        return self._took(start, TickSlot(due, behind, due + period), deadline + behind * period)

    def _fresh(self, earliest_s: float) -> bool:
        return self._ready_s is not None and self._ready_s >= earliest_s

    async def _result_or(self, deadline_s: float, earliest_s: float) -> None:
        """Until a result newer than `earliest_s` is ready, or the clock reaches the deadline:
        one future, woken by either (a result before `earliest_s` wakes it for nothing)."""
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

    def _took(self, start_s: float, slot: TickSlot, grid_s: float) -> TickSlot:
        """The next tick's nominal time, from the result this one takes (or the grid)."""
        ready_s, self._ready_s = self._ready_s, None
        period = self._period_s
        self._locked = ready_s is not None
        if ready_s is None:
            self._nominal_s = grid_s + period
        else:  # one period after the result, but never within half a period of this tick
            periods = max(1, math.ceil((start_s + period / 2 - ready_s) / period))
            self._nominal_s = ready_s + periods * period
        return slot


def tick_schedule(mode: TickMode, clock: Clock, period_s: float, *, early_s: float,
                  grace_s: float) -> TickSchedule:
    if mode == "deadline":
        return DeadlineSchedule(clock, period_s)
    return CameraSchedule(clock, period_s, early_s=early_s, grace_s=grace_s)
