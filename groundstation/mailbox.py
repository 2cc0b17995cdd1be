"""Bounded mailboxes: the one holder between a producer and its consumers.

A producer `put`s without ever blocking; when the mailbox is full the oldest item goes and
is counted (`dropped`), so a slow consumer works on fresh data and memory stays bounded. The
overflow policy is named: `LATEST_VALUE` keeps one item (camera frames, link streams: only the
newest is worth the work), `DROP_OLDEST` keeps the last `capacity` (every telemetry sample
between two ticks, the bus's publications). Two ways to read:
- a queue consumer `drain`s without waiting (the control tick) or `take`s, waiting for the
  next item (the localization worker);
- `stream()` readers (the link streams) each follow the newest value: a reader gets the newest
  value it has not seen and skips overwritten ones; reading takes the waiting items, so
  `dropped` counts what nobody read.
`close()` ends every stream and wakes every waiter. One event loop only (put from its thread).
"""

from __future__ import annotations

import asyncio
import enum
from collections import deque
from collections.abc import AsyncIterator, Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Overflow(enum.Enum):
    """What a full mailbox does with a new item: either way the oldest goes, counted."""

    LATEST_VALUE = "latest_value"  # capacity 1: the new item replaces the waiting one
    DROP_OLDEST = "drop_oldest"  # capacity N: the oldest of N waiting items goes


class Mailbox(Generic[T]):
    """A bounded buffer of `capacity` items; `received` and `dropped` count them."""

    def __init__(self, name: str, capacity: int = 1, *,
                 overflow: Overflow = Overflow.DROP_OLDEST) -> None:
        if capacity < 1:
            raise ValueError(f"mailbox {name}: capacity must be at least 1")
        if overflow is Overflow.LATEST_VALUE and capacity != 1:
            raise ValueError(f"mailbox {name}: a latest-value mailbox holds 1 item (capacity)")
        self.name = name
        self.overflow = overflow
        self._items: deque[T] = deque(maxlen=capacity)
        self._newest: T | None = None
        self._version = 0  # puts so far: a stream reader's cursor
        self._closed = False
        self._changed = asyncio.Event()
        self.received = 0
        self.dropped = 0

    @classmethod
    def latest_value(cls, name: str) -> Mailbox[T]:
        """A mailbox that keeps only the newest item."""
        return cls(name, 1, overflow=Overflow.LATEST_VALUE)

    @property
    def value(self) -> T | None:
        """The newest item put, read or not (None before the first)."""
        return self._newest

    @property
    def closed(self) -> bool:
        return self._closed

    def put(self, item: T) -> None:
        if len(self._items) == self._items.maxlen:
            self.dropped += 1
        self._items.append(item)
        self._newest = item
        self._version += 1
        self.received += 1
        self._wake()

    def drain(self) -> list[T]:
        """Every waiting item, oldest first; never waits."""
        items = list(self._items)
        self._items.clear()
        return items

    async def take(self) -> T:
        """The oldest waiting item, waiting for one; `EOFError` once closed and empty."""
        while not self._items:
            if self._closed:
                raise EOFError(f"mailbox {self.name} closed")
            await self._changed.wait()
        return self._items.popleft()

    def close(self) -> None:
        self._closed = True
        self._wake()

    async def stream(self) -> AsyncIterator[T]:
        """Yield the newest item (if any), then each newer one; ends on `close()`."""
        seen = 0
        while not self._closed:
            if self._version == seen or self._newest is None:
                await self._changed.wait()
                continue
            seen = self._version
            self._items.clear()  # read: what waited is no longer dropped unseen
            yield self._newest

    async def wait_for(self, predicate: Callable[[T], bool]) -> T:
        """The first item, current or future, for which `predicate` holds.

        A closed mailbox raises `EOFError` (the producer went away while waiting).
        """
        async for item in self.stream():
            if predicate(item):
                return item
        raise EOFError(f"mailbox {self.name} closed")

    def counters(self) -> dict[str, int]:
        return {f"{self.name}_received": self.received, f"{self.name}_dropped": self.dropped}

    def _wake(self) -> None:
        # A fresh event per change: every waiter wakes, and none misses a later change.
        self._changed.set()
        self._changed = asyncio.Event()
