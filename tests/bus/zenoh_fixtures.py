"""Real zenoh sessions for the bus tests: free ports, a second session, blocking calls
moved off the event loop."""

from __future__ import annotations

import asyncio
import json
import threading
from typing import Any

import zenoh

from groundstation.bus.settings import BusParams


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
