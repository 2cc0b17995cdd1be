"""Clocks that drive the emulator: the wall clock, or a virtual one advanced by the caller.

Both count seconds from the emulator's start (the vehicle's boot: MAVLink `time_boot_ms`
and the camera's `X-Timestamp` are on this clock).

- `RealTimeClock`: asyncio's monotonic loop time. Waiting is always until an absolute
  deadline, so periodic work never drifts (never `sleep(period)`).
- `LockstepClock`: time stands still until the caller calls `advance_to(t_s)`, which runs
  every listener (the emulator's runner) up to that time before returning. Tests fly a whole
  mission this way many times faster than real time, with identical results for one seed.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable


class RealTimeClock:
    """Seconds since construction on the event loop's monotonic clock."""

    def __init__(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._t0 = self._loop.time()

    def now_s(self) -> float:
        return self._loop.time() - self._t0

    async def sleep_until(self, t_s: float) -> None:
        """Return at (or just after) the absolute time t_s; at once if it has passed."""
        delay = t_s - self.now_s()
        if delay > 0:
            await asyncio.sleep(delay)


class LockstepClock:
    """A virtual clock; `advance_to` moves it and drives the listeners synchronously."""

    def __init__(self) -> None:
        self._t_s = 0.0
        self._listeners: list[Callable[[float], None]] = []

    def now_s(self) -> float:
        return self._t_s

    def subscribe(self, listener: Callable[[float], None]) -> None:
        self._listeners.append(listener)

    def advance_to(self, t_s: float) -> None:
        """Move time forward to t_s (never back) and let every listener catch up."""
        if t_s < self._t_s:
            raise ValueError(f"lockstep time cannot go back: {t_s} < {self._t_s}")
        self._t_s = t_s
        for listener in self._listeners:
            listener(t_s)

    def advance(self, dt_s: float) -> None:
        self.advance_to(self._t_s + dt_s)
