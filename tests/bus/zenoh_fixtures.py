"""Real zenoh sessions for the bus tests: free ports, a second session, blocking calls
moved off the event loop."""

from __future__ import annotations

import asyncio
import contextlib
import json
import threading
import time
from collections.abc import AsyncIterator
from typing import Any

import zenoh

from groundstation.bus import credential, schema
from groundstation.bus.settings import BusParams
from groundstation.bus.zenoh_bus import CommandQueue, ZenohBus
from tests.support.ports import free_tcp_port


def bus_params(port: int, **changes: Any) -> BusParams:
    return BusParams(listen=(f"tcp/127.0.0.1:{port}",), **changes)


def other_session(port: int) -> zenoh.Session:
    """A second session with its own config: scouting off, connected to the bus endpoint."""
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", "[]")
    config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return zenoh.open(config)


class Collector:
    """Samples received on zenoh's threads, readable from the test."""

    def __init__(self) -> None:
        self.samples: list[tuple[str, dict[str, Any]]] = []
        self._lock = threading.Lock()

    def __call__(self, sample: zenoh.Sample) -> None:
        with self._lock:
            self.samples.append((str(sample.key_expr), json.loads(sample.payload.to_bytes())))

    def count(self) -> int:
        with self._lock:
            return len(self.samples)


async def query(session: zenoh.Session, key: str, payload: bytes | None,
                ) -> list[dict[str, Any]]:
    """A get, run in a thread so the loop (serving the queryable) keeps going."""

    def blocking() -> list[dict[str, Any]]:
        replies = session.get(key, payload=payload, timeout=3.0)
        return [json.loads(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]

    return await asyncio.to_thread(blocking)


def signed(vehicle: str, kind: schema.CommandKind, body: dict[str, Any], *,
           key: bytes | None = None, unix_time_s: float | None = None) -> bytes:
    """`body` signed for `groundstation/<vehicle>/cmd/<kind>` with the operator key (the one
    the bus made under the test's XDG_CONFIG_HOME, unless `key` is given)."""
    key = key if key is not None else credential.load_or_create_key(
        credential.default_key_path())
    return schema.to_json(credential.sign(key, schema.command_key(vehicle, kind), body,
                                          unix_time_s=time.time() if unix_time_s is None
                                          else unix_time_s))


@contextlib.asynccontextmanager
async def serving(**changes: Any) -> AsyncIterator[tuple[ZenohBus, CommandQueue, zenoh.Session]]:
    """A bus serving drone1's commands on a free port, and another session connected to it."""
    port = free_tcp_port()
    async with ZenohBus(bus_params(port, **changes)) as bus:
        inbox = bus.serve_commands("drone1")
        session = await asyncio.to_thread(other_session, port)
        try:
            await asyncio.sleep(0.3)  # the queryables reach the other session
            yield bus, inbox, session
        finally:
            session.close()  # type: ignore[no-untyped-call]
