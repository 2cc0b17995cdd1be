"""Bounded mailboxes between the runtime's producer tasks and the control tick.

A producer (the telemetry, frame and range pumps, the localization worker) `put`s without
ever blocking; when the mailbox is full the oldest item goes and is counted, so a slow tick
works on fresh data and memory stays bounded. With capacity 1 that is the latest-value
policy (camera frames: only the newest is worth localizing); larger capacities keep every
telemetry sample between two ticks for the estimator. The tick `drain`s without waiting;
the localization worker `take`s, waiting for the next item. One event loop only.
"""

from __future__ import annotations

import asyncio
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")


class Mailbox(Generic[T]):
    """A drop-oldest buffer of `capacity` items; `received` and `dropped` count them."""

    def __init__(self, name: str, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"mailbox {name}: capacity must be at least 1")
        self.name = name
        self._items: deque[T] = deque(maxlen=capacity)
        self._ready = asyncio.Event()
        self.received = 0
        self.dropped = 0

    def put(self, item: T) -> None:
        if len(self._items) == self._items.maxlen:
            self.dropped += 1
        self._items.append(item)
        self.received += 1
        self._ready.set()

    def drain(self) -> list[T]:
        """Every waiting item, oldest first; never waits."""
        items = list(self._items)
        self._items.clear()
        self._ready.clear()
        return items

    async def take(self) -> T:
        """The oldest waiting item, waiting for one if there is none."""
        while not self._items:
            self._ready.clear()
            await self._ready.wait()
        item = self._items.popleft()
        if not self._items:
            self._ready.clear()
        return item

    def counters(self) -> dict[str, int]:
        return {f"{self.name}_received": self.received, f"{self.name}_dropped": self.dropped}
