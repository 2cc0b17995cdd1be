"""The live page's source during a flight: the zenoh bus (`groundstation view`, `fly --view`).

It opens its own zenoh client session (as every operator tool does: docs/zenoh-schema.md),
subscribes to every vehicle's `state`, `path`, `obstacles`, `moving`, `events` and `camera` and
to the emulator's `sim/<vehicle>/truth`, and passes each payload on to the server. The page's
commands are built and signed with the operator key as `groundstation cmd` does, and sent as
queries.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import zenoh

from groundstation.bus import schema
from groundstation.bus.zenoh_bus import open_client
from groundstation.commands.cmd import command_body, send_signed
from groundstation.errors import InputError

if TYPE_CHECKING:
    from groundstation.view.server import ViewServer

TOPICS = ("state", "path", "obstacles", "moving", "events", "camera")
TRUTH_KEYS = "sim/*/truth"


class BusSource:
    """The bus, on a client session to `connect` (a `PayloadSource` of `ViewServer`)."""

    def __init__(self, *, connect: Sequence[str], operator_key: bytes,
                 zenoh_config_file: str = "") -> None:
        self._connect = list(connect)
        self._key = operator_key
        self._zenoh_config_file = zenoh_config_file
        self._session: zenoh.Session | None = None
        self._subscribers: list[zenoh.Subscriber[None]] = []

    async def start(self, pages: ViewServer) -> None:
        loop = asyncio.get_running_loop()
        self._session = await asyncio.to_thread(open_client, self._connect,
                                                self._zenoh_config_file)

        def on_sample(sample: zenoh.Sample) -> None:  # zenoh's thread
            with contextlib.suppress(RuntimeError):  # the loop closed: nobody is watching
                loop.call_soon_threadsafe(pages.forward, str(sample.key_expr),
                                          _decoded(sample.payload.to_bytes()))

        keys = [f"{schema.KEY_ROOT}/*/{topic}" for topic in TOPICS] + [TRUTH_KEYS]
        self._subscribers = [self._session.declare_subscriber(k, on_sample) for k in keys]

    async def command(self, vehicle: str, kind: schema.CommandKind,
                      coordinates: Sequence[float]) -> dict[str, Any]:
        body = command_body(kind, coordinates)
        if self._session is None:
            raise InputError("the bus is closed")
        # zenoh's query blocks until the reply: in a thread, never on the flight's loop.
        return await asyncio.to_thread(send_signed, self._session, self._key, vehicle, kind,
                                       body)

    async def stop(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()  # type: ignore[no-untyped-call]
        if self._session is not None:
            await asyncio.to_thread(self._session.close)


def _decoded(raw: bytes) -> object:
    """The payload's JSON value; None when it is not JSON (the server counts it malformed)."""
    try:
        return json.loads(raw)
    except (ValueError, UnicodeDecodeError):
        return None
