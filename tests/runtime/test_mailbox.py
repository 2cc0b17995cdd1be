"""Mailboxes never block a producer, drop the oldest item when full and count it."""

from __future__ import annotations

import asyncio

import pytest

from groundstation.mailbox import Mailbox


def test_a_full_mailbox_drops_the_oldest_and_counts_it() -> None:
    box: Mailbox[int] = Mailbox("telemetry", 3)
    for i in range(5):
        box.put(i)
    assert box.drain() == [2, 3, 4]
    assert box.drain() == []
    assert box.counters() == {"telemetry_received": 5, "telemetry_dropped": 2}
    with pytest.raises(ValueError, match="capacity"):
        Mailbox("x", 0)


async def test_take_waits_for_the_next_item_and_latest_value_keeps_one() -> None:
    frames: Mailbox[str] = Mailbox("frames", 1)
    waiter = asyncio.ensure_future(frames.take())
    await asyncio.sleep(0)
    assert not waiter.done()
    frames.put("a")
    assert await asyncio.wait_for(waiter, 1.0) == "a"
    frames.put("b")
    frames.put("c")  # overwrites b: only the newest frame is worth localizing
    assert await asyncio.wait_for(frames.take(), 1.0) == "c"
    assert frames.dropped == 1
