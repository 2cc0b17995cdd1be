"""What every `DroneLink` adapter shares: its telemetry and range streams read from its
mailboxes, and leaving `async with` closes it (each adapter says how, in `_close`)."""

from __future__ import annotations

from collections.abc import AsyncIterator
from types import TracebackType

from groundstation.mailbox import Mailbox
from groundstation.types import RangeReading, Telemetry


class MailboxStreams:
    """The base of the adapters: latest-value streams of telemetry and range sweeps."""

    def __init__(self) -> None:
        self._telemetry: Mailbox[Telemetry] = Mailbox.latest_value("telemetry")
        self._ranges: Mailbox[RangeReading] = Mailbox.latest_value("ranges")

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self._close()

    async def _close(self) -> None:
        """Stop the adapter's tasks and close its mailboxes."""
        raise NotImplementedError

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self._telemetry.stream()

    def ranges(self) -> AsyncIterator[RangeReading]:
        return self._ranges.stream()
