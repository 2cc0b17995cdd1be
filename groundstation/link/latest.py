"""What the links wait on: latest-value mailboxes and deadlines on a `Clock`.

`Latest` is the mailbox behind every link stream (telemetry, camera frames, range sweeps):
the writer overwrites, each reader gets the newest value it missed, so a slow consumer skips
stale values instead of working through a backlog; it counts what nobody read. Single event
loop only (put from the loop's thread). `within` bounds a wait by a deadline on any `Clock`
(a lockstep clock included), `EventLoopClock` is the real-time one, and
`wait_for_flight_state` is the one place where a link waits for the drone to report a state.
`DatagramCallbacks` and `cancel_and_wait` are the asyncio plumbing every adapter shares.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable
from typing import Any, Generic, TypeVar

from groundstation.errors import LinkError, LinkTimeoutError
from groundstation.ports import Clock
from groundstation.types import FlightState, Telemetry

T = TypeVar("T")


class Latest(Generic[T]):
    """Holds the newest value; `stream()` yields every value a reader has not seen yet,
    skipping overwritten ones. `close()` ends every stream."""

    def __init__(self) -> None:
        self._value: T | None = None
        self._version = 0
        self._taken = True  # nothing unread yet
        self._closed = False
        self._changed = asyncio.Event()
        self.overwritten = 0  # values replaced before any reader took them

    @property
    def value(self) -> T | None:
        """The newest value, or None before the first."""
        return self._value

    def put(self, value: T) -> None:
        if not self._taken:
            self.overwritten += 1
        self._value = value
        self._version += 1
        self._taken = False
        self._changed.set()
        self._changed = asyncio.Event()

    def close(self) -> None:
        self._closed = True
        self._changed.set()

    async def stream(self) -> AsyncIterator[T]:
        """Yield the current value (if any), then each newer one; ends on `close()`."""
        seen = 0
        while not self._closed:
            if self._version == seen or self._value is None:
                await self._changed.wait()
                continue
            seen = self._version
            self._taken = True
            yield self._value

    async def wait_for(self, predicate: Callable[[T], bool]) -> T:
        """The first value, current or future, for which `predicate` holds.

        Raises `asyncio.CancelledError` only when cancelled; a closed mailbox raises
        `EOFError` (the link went away while waiting).
        """
        async for value in self.stream():
            if predicate(value):
                return value
        raise EOFError("the link closed")




class EventLoopClock:
    """The running event loop's monotonic clock, as a `Clock`."""

    def now_s(self) -> float:
        return asyncio.get_running_loop().time()

    async def sleep_until(self, deadline_s: float) -> None:
        await asyncio.sleep(max(0.0, deadline_s - self.now_s()))


class DatagramCallbacks(asyncio.DatagramProtocol):
    """A UDP endpoint's protocol that hands datagrams and socket errors to two callbacks."""

    def __init__(self, on_datagram: Callable[[bytes, Any], None],
                 on_error: Callable[[Exception], None]) -> None:
        self._on_datagram = on_datagram
        self._on_error = on_error

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        self._on_error(exc)


async def cancel_and_wait(tasks: Iterable[asyncio.Task[Any]]) -> None:
    """Cancel every task, then wait for each to end: stopping is deterministic."""
    pending = list(tasks)
    for task in pending:
        task.cancel()
    for task in pending:
        with contextlib.suppress(asyncio.CancelledError):
            await task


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


async def wait_for_flight_state(telemetry: Latest[Telemetry], state: FlightState, *,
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
