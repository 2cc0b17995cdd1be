"""What the links wait on: deadlines on a `Clock`, the drone's flight state, its first word.

`within` bounds a wait by a deadline on any `Clock` (a lockstep clock included);
`EventLoopClock` is the real-time one. `wait_for_flight_state` is the one place where a link
waits for the drone to report a state, and `connect_or_close` the one place where entering a
link waits for the drone to be heard (and closes what it opened when it is not).
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Awaitable, Callable
from typing import TypeVar

from groundstation.errors import LinkError, LinkTimeoutError
from groundstation.mailbox import Mailbox
from groundstation.ports import Clock
from groundstation.types import FlightState, Telemetry

T = TypeVar("T")


class EventLoopClock:
    """The running event loop's monotonic clock, as a `Clock`."""

    def now_s(self) -> float:
        return asyncio.get_running_loop().time()

    async def sleep_until(self, deadline_s: float) -> None:
        await asyncio.sleep(max(0.0, deadline_s - self.now_s()))


async def within(clock: Clock, deadline_s: float, awaitable: Awaitable[T]) -> T:
    """Await `awaitable`, or raise `TimeoutError` at `deadline_s` on `clock` (cancelling it)."""
    work = asyncio.ensure_future(awaitable)
    timer = asyncio.ensure_future(clock.sleep_until(deadline_s))
    try:
        await asyncio.wait((work, timer), return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in (work, timer):
            if not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
    if not work.done() or work.cancelled():
        raise TimeoutError
    return work.result()


async def wait_for_flight_state(telemetry: Mailbox[Telemetry], state: FlightState, *,
                                action: str, clock: Clock, deadline_s: float) -> None:
    """Wait until the telemetry reports `state`, at most until `deadline_s`."""
    try:
        await within(clock, deadline_s, telemetry.wait_for(lambda t: t.flight_state is state))
    except TimeoutError:
        latest = telemetry.value
        now = latest.flight_state if latest is not None else "no telemetry"
        raise LinkTimeoutError(f"{action} accepted, but the drone did not report {state} "
                               f"in time (it reports: {now})") from None
    except EOFError:
        raise LinkError(f"{action}: the link closed while waiting") from None


async def connect_or_close(ready: asyncio.Event, timeout_s: float, *,
                           close: Callable[[], Awaitable[None]],
                           silence_report: Callable[[], str]) -> None:
    """Wait for `ready` at most `timeout_s`; otherwise (or when interrupted) `close()` and
    raise `LinkTimeoutError` with what `silence_report()` says was (not) heard."""
    try:
        async with asyncio.timeout(timeout_s):
            await ready.wait()
    except TimeoutError:
        report = silence_report()
        await close()
        raise LinkTimeoutError(report) from None
    except BaseException:
        await close()
        raise
