"""The zenoh bus: publishes the ground station's JSON payloads and answers operator commands.

By default a zenoh peer listening on `tcp/127.0.0.1:7447` with multicast scouting off, so
nothing leaves the machine unless the config says so; other programs connect to that
endpoint (docs/zenoh-schema.md). `zenoh_config_file` may name a zenoh JSON5 config for what
a lab adds (TLS, user-password authentication, access control); the endpoint and scouting
keys of `BusParams` are applied on top of it.

Publishing never blocks the caller: payloads are serialised at once and queued (drop-oldest,
counted); a task puts them. Commands arrive as queries on `groundstation/<vehicle>/cmd/*`.
zenoh calls the queryable on its own threads; the query is handed to the event loop with
`call_soon_threadsafe`, validated there (`schema.parse_command`, then the runtime's goal
check), queued in a bounded FIFO, and answered at once with acceptance or the reason.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from types import TracebackType
from typing import Self

import zenoh

from groundstation.bus import schema
from groundstation.bus.settings import BusParams
from groundstation.errors import ConfigError
from groundstation.ports import GoalCheck, JsonObject
from groundstation.types import OperatorCommand, OperatorGoal

log = logging.getLogger(__name__)

def zenoh_config(params: BusParams) -> zenoh.Config:
    """The zenoh session config for `params` (also used by `watch` and the examples)."""
    if params.zenoh_config_file:
        path = Path(params.zenoh_config_file)
        try:
            config = zenoh.Config.from_file(str(path))
        except zenoh.ZError as exc:
            raise ConfigError(f"{path}: not a usable zenoh config: {exc}") from None
    else:
        config = zenoh.Config()
    config.insert_json5("mode", json.dumps(params.mode))
    config.insert_json5("listen/endpoints", json.dumps(list(params.listen)))
    config.insert_json5("connect/endpoints", json.dumps(list(params.connect)))
    config.insert_json5("scouting/multicast/enabled", json.dumps(params.multicast_scouting))
    return config


def open_session(params: BusParams, *, fail_fast: bool = False) -> zenoh.Session:
    """Open a zenoh session; a refusal (port in use, bad config, `fail_fast` and no peer
    reachable) is a ConfigError naming the endpoints."""
    config = zenoh_config(params)
    if fail_fast:
        config.insert_json5("connect/exit_on_failure", "true")
        config.insert_json5("connect/timeout_ms", "2000")
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        where = ", ".join([f"listen {e}" for e in params.listen]
                          + [f"connect {e}" for e in params.connect])
        raise ConfigError(f"zenoh: cannot open a session ({where}): {exc}") from None


@dataclass(slots=True)
class BusCounters:
    published: int = 0
    publish_dropped: int = 0  # the outbox was full: the oldest payload went
    publish_failed: int = 0  # zenoh refused a put
    publish_bad_payload: int = 0  # not serialisable (NaN, Inf, a non-JSON value)
    commands_accepted: int = 0
    commands_rejected: int = 0
    commands_evicted: int = 0  # a waiting goal dropped to make room for land / abort

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class CommandQueue:
    """A bounded FIFO of accepted commands (the `CommandInbox` port).

    When full, a goal is refused; a land or an abort evicts the oldest waiting goal instead,
    so a stop request is never lost behind a queue of goals.
    """

    def __init__(self, size: int, counters: BusCounters) -> None:
        self._size = size
        self._items: deque[OperatorCommand] = deque()
        self._ready = asyncio.Event()
        self._counters = counters

    def offer(self, cmd: OperatorCommand) -> str | None:
        """Queue `cmd`; the reason when it cannot be queued."""
        if len(self._items) >= self._size:
            goals = [c for c in self._items if isinstance(c, OperatorGoal)]
            if isinstance(cmd, OperatorGoal) or not goals:
                return f"busy: {len(self._items)} commands are waiting"
            self._items.remove(goals[0])
            self._counters.commands_evicted += 1
        self._items.append(cmd)
        self._ready.set()
        return None

    def poll(self) -> OperatorCommand | None:
        if not self._items:
            return None
        cmd = self._items.popleft()
        if not self._items:
            self._ready.clear()
        return cmd

    async def get(self) -> OperatorCommand:
        while not self._items:
            await self._ready.wait()
        cmd = self.poll()
        assert cmd is not None
        return cmd


class ZenohBus:
    """The `Bus` port on zenoh. `async with ZenohBus(params) as bus: ...`."""

    def __init__(self, params: BusParams | None = None) -> None:
        self.params = params or BusParams()
        self._counters = BusCounters()
        self._outbox: deque[tuple[str, bytes]] = deque()
        self._pending = asyncio.Event()
        self._session: zenoh.Session | None = None
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._queryables: list[zenoh.Queryable[None]] = []
        self._drain: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    async def __aenter__(self) -> Self:
        self._loop = asyncio.get_running_loop()
        self._session = await asyncio.to_thread(open_session, self.params)
        self._drain = self._loop.create_task(self._drain_outbox(), name="zenoh-publish")
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        if self._drain is not None:
            self._drain.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._drain
        self._flush()
        # zenoh's stubs leave undeclare() and drop() unannotated, hence the ignores.
        for queryable in self._queryables:
            queryable.undeclare()  # type: ignore[no-untyped-call]
        self._queryables.clear()
        for publisher in self._publishers.values():
            publisher.undeclare()  # type: ignore[no-untyped-call]
        self._publishers.clear()
        if self._session is not None:
            session, self._session = self._session, None
            await asyncio.to_thread(session.close)

    @property
    def counters(self) -> Mapping[str, int]:
        return self._counters.as_dict()

    # ---- publishing ---------------------------------------------------------------------

    def publish(self, key: str, payload: JsonObject) -> None:
        try:
            data = schema.to_json(payload)
        except (TypeError, ValueError) as exc:
            self._counters.publish_bad_payload += 1
            log.warning("not published on %s: %s", key, exc)
            return
        if len(self._outbox) >= self.params.outbox_size:
            self._outbox.popleft()
            self._counters.publish_dropped += 1
        self._outbox.append((key, data))
        self._pending.set()

    async def _drain_outbox(self) -> None:
        while True:
            await self._pending.wait()
            self._pending.clear()
            self._flush()

    def _flush(self) -> None:
        while self._outbox and self._session is not None:
            key, data = self._outbox.popleft()
            try:
                self._publisher(key).put(data)
            except zenoh.ZError as exc:
                self._counters.publish_failed += 1
                log.warning("zenoh put on %s failed: %s", key, exc)
                continue
            self._counters.published += 1

    def _publisher(self, key: str) -> zenoh.Publisher:
        publisher = self._publishers.get(key)
        if publisher is None:
            assert self._session is not None
            publisher = self._session.declare_publisher(
                key, encoding=zenoh.Encoding.APPLICATION_JSON,
                congestion_control=zenoh.CongestionControl.DROP)
            self._publishers[key] = publisher
        return publisher

    # ---- commands -----------------------------------------------------------------------

    def serve_commands(self, vehicle: str, check_goal: GoalCheck | None = None) -> CommandQueue:
        if self._session is None or self._loop is None:
            raise RuntimeError("serve_commands() needs an open bus (async with)")
        inbox = CommandQueue(self.params.command_queue_size, self._counters)
        loop = self._loop
        for kind in schema.COMMAND_KINDS:
            key = schema.command_key(vehicle, kind)

            def on_query(query: zenoh.Query, kind: schema.CommandKind = kind) -> None:
                # zenoh's thread: only hand over to the loop.
                try:
                    loop.call_soon_threadsafe(self._answer, query, vehicle, kind, inbox,
                                              check_goal)
                except RuntimeError:  # the loop is closed: the ground station is stopping
                    self._reply(query, vehicle, kind, schema.Rejection("shutting down"))

            self._queryables.append(self._session.declare_queryable(key, on_query))
        return inbox

    def _answer(self, query: zenoh.Query, vehicle: str, kind: schema.CommandKind,
                inbox: CommandQueue, check_goal: GoalCheck | None) -> None:
        payload = query.payload.to_bytes() if query.payload is not None else None
        verdict = schema.parse_command(kind, vehicle, payload)
        if not isinstance(verdict, schema.Rejection):
            reason = None
            if isinstance(verdict, OperatorGoal) and check_goal is not None:
                reason = check_goal(verdict)
            if reason is None:
                reason = inbox.offer(verdict)
            if reason is not None:
                verdict = schema.Rejection(reason, verdict.request_id)
        self._reply(query, vehicle, kind, verdict)

    def _reply(self, query: zenoh.Query, vehicle: str, kind: schema.CommandKind,
               verdict: OperatorCommand | schema.Rejection) -> None:
        if isinstance(verdict, schema.Rejection):
            self._counters.commands_rejected += 1
            log.info("command %s for %s rejected: %s", kind, vehicle, verdict.reason)
            accepted, reason = False, verdict.reason
        else:
            self._counters.commands_accepted += 1
            accepted, reason = True, ""
        reply = schema.reply_payload(vehicle=vehicle, command=kind, accepted=accepted,
                                     reason=reason, request_id=verdict.request_id)
        try:
            query.reply(schema.command_key(vehicle, kind), schema.to_json(reply),
                        encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError as exc:
            log.warning("reply to %s command failed: %s", kind, exc)
        finally:
            query.drop()  # type: ignore[no-untyped-call]
