"""The background tasks of one link: spawned named, crashes logged, stopped deterministically.

Stopping cancels every task, then waits for each to end (aiortc's habit), so nothing a link
started outlives its `async with`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Coroutine, Iterable
from typing import Any

log = logging.getLogger(__name__)


class LinkTasks:
    """Tasks named `{prefix}-{name}`; a task that stops with an exception is logged."""

    def __init__(self, prefix: str) -> None:
        self._prefix = prefix
        self._tasks: list[asyncio.Task[None]] = []

    def spawn(self, coro: Coroutine[Any, Any, None], name: str) -> None:
        task = asyncio.get_running_loop().create_task(coro, name=f"{self._prefix}-{name}")
        task.add_done_callback(_log_crash)
        self._tasks.append(task)

    async def stop(self) -> None:
        """Cancel every task, then wait for each to end."""
        await cancel_and_wait(self._tasks)
        self._tasks.clear()


async def cancel_and_wait(tasks: Iterable[asyncio.Task[Any]]) -> None:
    """Cancel every task, then wait for each to end: stopping is deterministic."""
    pending = list(tasks)
    for task in pending:
        task.cancel()
    for task in pending:
        with contextlib.suppress(asyncio.CancelledError):
            await task


def _log_crash(task: asyncio.Task[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("%s stopped", task.get_name(), exc_info=task.exception())
