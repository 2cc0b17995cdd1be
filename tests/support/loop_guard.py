"""A guard that fails a test whose code blocks the event loop for longer than a threshold.

    async with loop_guard(threshold_s=0.02) as watch:
        await runtime.run()
    print(watch.worst_gap_s)

Two witnesses, both running only inside the `async with`:
- asyncio's debug mode with `slow_callback_duration` set to the threshold: its "Executing
  <Handle or Task ...> took 0.051 seconds" warnings (logger `asyncio`) name each callback
  that held the loop too long (a task's step, a protocol's `datagram_received`, a timer);
- a watchdog task that asks to wake every `interval_s` (1 ms) and keeps the largest lateness
  of its wake-ups: the longest stretch the loop could not run it, whoever held it.

The verdict is the first witness's: a callback named. Code that is not under test belongs on
a loop of its own (the in-process emulator in `test_loop_blocking.py` runs in a thread). The
watchdog's gap also counts the moments the operating system did not schedule the process,
or another thread held the GIL (tens of ms on a loaded 2-core machine, with nothing
blocking), so it is a figure to report, and the verdict only when `name_culprits` is off.
On leaving, `LoopBlockedError` (an AssertionError) is raised with the culprits; `watch`
keeps the figures either way.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator
from dataclasses import dataclass, field

ASYNCIO_LOGGER = logging.getLogger("asyncio")


class LoopBlockedError(AssertionError):
    """The event loop was held longer than the guard's threshold."""


@dataclass
class LoopWatch:
    """What the guard saw: the worst watchdog lateness and asyncio's slow-callback reports."""

    threshold_s: float
    by_callbacks: bool
    worst_gap_s: float = 0.0
    wakeups: int = 0
    slow_callbacks: list[str] = field(default_factory=list)

    def verdict(self) -> str | None:
        """Why the loop counts as blocked, or None when it does not."""
        threshold_ms = self.threshold_s * 1e3
        if self.by_callbacks:
            if not self.slow_callbacks:
                return None
            return (f"the event loop was held over {threshold_ms:.0f} ms by "
                    f"{len(self.slow_callbacks)} callback(s): " + "; ".join(self.slow_callbacks))
        if self.worst_gap_s <= self.threshold_s:
            return None
        return (f"the event loop was held for {self.worst_gap_s * 1e3:.1f} ms (threshold "
                f"{threshold_ms:.0f} ms, {self.wakeups} watchdog wake-ups)")


class _SlowCallbacks(logging.Handler):
    """Collects asyncio's debug-mode "Executing ... took ..." warnings."""

    def __init__(self, into: list[str]) -> None:
        super().__init__(logging.WARNING)
        self._into = into

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if message.startswith("Executing"):
            self._into.append(message)


async def _watchdog(watch: LoopWatch, interval_s: float) -> None:
    loop = asyncio.get_running_loop()
    while True:
        asked = loop.time() + interval_s
        await asyncio.sleep(interval_s)
        watch.wakeups += 1
        watch.worst_gap_s = max(watch.worst_gap_s, loop.time() - asked)


@contextlib.asynccontextmanager
async def loop_guard(threshold_s: float, *, interval_s: float = 0.001,
                     name_culprits: bool = True) -> AsyncIterator[LoopWatch]:
    """Watch the running loop for the body's duration; raise `LoopBlockedError` on a block.

    `name_culprits` turns on asyncio's debug mode meanwhile (it costs a stack capture per
    scheduled callback) and judges by it; off, the watchdog's gap is the verdict.
    """
    loop = asyncio.get_running_loop()
    watch = LoopWatch(threshold_s, by_callbacks=name_culprits)
    handler = _SlowCallbacks(watch.slow_callbacks)
    was_debug, was_slow_s = loop.get_debug(), loop.slow_callback_duration
    if name_culprits:
        loop.set_debug(True)
        loop.slow_callback_duration = threshold_s
        ASYNCIO_LOGGER.addHandler(handler)
    watchdog = asyncio.create_task(_watchdog(watch, interval_s), name="loop-guard watchdog")
    try:
        await asyncio.sleep(0)  # the watchdog is asleep before the body runs
        yield watch
        await asyncio.sleep(2 * interval_s)  # a block at the very end is still seen
    finally:
        watchdog.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await watchdog
        ASYNCIO_LOGGER.removeHandler(handler)
        loop.set_debug(was_debug)
        loop.slow_callback_duration = was_slow_s
    verdict = watch.verdict()
    if verdict is not None:
        raise LoopBlockedError(verdict)
