"""The zenoh bus: publishes the ground station's JSON payloads and answers operator commands.

By default a zenoh peer listening on `tcp/127.0.0.1:7447` with multicast scouting off, so
nothing leaves the machine unless the config says so; other programs connect to that
endpoint (docs/zenoh-schema.md). `zenoh_config_file` may name a zenoh JSON5 config for what
a lab adds (TLS, user-password authentication, access control); the endpoint and scouting
keys of `BusParams` are applied on top of it.

Publishing never blocks the caller: payloads are serialised at once and queued (drop-oldest,
counted); a task puts them. Commands arrive as queries on `groundstation/<vehicle>/cmd/*`.
zenoh calls the queryable on its own threads, and every query is answered: there, at once,
what needs nothing of the loop is refused (a payload too large, too deep or not a JSON
object; no valid operator signature, `credential`; more than the vehicle's token bucket
allows, "rate limited"), so a flood never queues work for the control tick. The rest is
handed to the event loop with `call_soon_threadsafe` (at most `command_queue_size` in
flight), validated there (`schema.command_from`, then the runtime's goal check), queued in
a bounded FIFO, and answered with acceptance or the reason. Refusals for the credential are
also published as a `command` event, at most one a second, with how many there were.

Other vehicles' `state` and `path` (`peers`) arrive on zenoh's threads too: each sample is
checked there and left in a bounded `PeerMailbox` the flight loop polls without waiting.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import TracebackType
from typing import Self

import zenoh

from groundstation.bus import schema
from groundstation.bus.credential import Verifier, key_path, load_or_create_key
from groundstation.bus.peers import PeerMailbox
from groundstation.bus.rate_limit import TokenBucket
from groundstation.bus.settings import DEFAULT_ENDPOINT, BusParams
from groundstation.errors import ConfigError, InputError
from groundstation.planning.geometry import RoomLike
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


FAIL_FAST_TIMEOUT_MS = 1500


def open_session(params: BusParams, *, fail_fast: bool = False) -> zenoh.Session:
    """Open a zenoh session; a refusal (port in use, bad config, `fail_fast` and no peer
    reachable) is a ConfigError naming the endpoints."""
    config = zenoh_config(params)
    if fail_fast:
        config.insert_json5("connect/exit_on_failure", "true")
        # A refused authentication looks like an unreachable peer: say so within 2 s (R9).
        config.insert_json5("connect/timeout_ms", str(FAIL_FAST_TIMEOUT_MS))
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        where = ", ".join([f"listen {e}" for e in params.listen]
                          + [f"connect {e}" for e in params.connect])
        raise ConfigError(f"zenoh: cannot open a session ({where}): {exc}") from None


def open_client(connect: Sequence[str], zenoh_config_file: str = "") -> zenoh.Session:
    """An operator tool's client session to the ground station (`watch`, `cmd`): a bad
    endpoint or no ground station answering within 2 s is an InputError."""
    endpoints = tuple(connect or [DEFAULT_ENDPOINT])
    try:
        params = BusParams(listen=(), connect=endpoints, mode="client",
                           zenoh_config_file=zenoh_config_file)
    except ValueError as exc:  # FieldError: a malformed endpoint
        raise InputError(f"--connect: {exc}") from None
    try:
        return open_session(params, fail_fast=True)
    except ConfigError as exc:
        raise InputError(f"cannot reach a ground station at {', '.join(endpoints)} (is "
                         f"`groundstation fly` running, and listening there?): {exc}") from None


@dataclass(slots=True)
class BusCounters:
    published: int = 0
    publish_dropped: int = 0  # the outbox was full: the oldest payload went
    publish_failed: int = 0  # zenoh refused a put
    publish_bad_payload: int = 0  # not serialisable (NaN, Inf, a non-JSON value)
    commands_accepted: int = 0
    commands_rejected: int = 0  # refused, whatever the reason (the reply says it)
    commands_unauthenticated: int = 0  # of those: no, a wrong, a stale or a replayed signature
    commands_rate_limited: int = 0  # answered "rate limited" (not in commands_rejected)
    commands_evicted: int = 0  # a waiting goal dropped to make room for land / abort / kill

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class CommandQueue:
    """A bounded FIFO of accepted commands (the `CommandInbox` port).

    When full, a goal is refused; a land, an abort or a kill evicts the oldest waiting goal instead,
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
        self._subscribers: list[zenoh.Subscriber[None]] = []
        self._drain: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._lock = threading.Lock()  # counters and hand-offs: zenoh's threads and the loop
        self._verifier: Verifier | None = None

    async def __aenter__(self) -> Self:
        self._loop = asyncio.get_running_loop()
        if self.params.require_operator_key:
            key = load_or_create_key(key_path(self.params.operator_key_file))
            self._verifier = Verifier(key)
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
        for subscriber in self._subscribers:
            subscriber.undeclare()  # type: ignore[no-untyped-call]
        self._subscribers.clear()
        for publisher in self._publishers.values():
            publisher.undeclare()  # type: ignore[no-untyped-call]
        self._publishers.clear()
        if self._session is not None:
            session, self._session = self._session, None
            await asyncio.to_thread(session.close)

    @property
    def counters(self) -> Mapping[str, int]:
        with self._lock:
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

    # ---- peers --------------------------------------------------------------------------

    def peers(self, vehicle: str, room: RoomLike) -> PeerMailbox:
        if self._session is None:
            raise RuntimeError("peers() needs an open bus (async with)")
        mailbox = PeerMailbox(schema.check_vehicle_name(vehicle), room, time.monotonic)

        def on_sample(sample: zenoh.Sample) -> None:  # zenoh's thread: parse, hand over
            mailbox.offer(str(sample.key_expr), sample.payload.to_bytes())

        for key in (schema.ALL_STATES, schema.ALL_PATHS):
            self._subscribers.append(self._session.declare_subscriber(key, on_sample))
        return mailbox

    # ---- commands -----------------------------------------------------------------------

    def serve_commands(self, vehicle: str, check_goal: GoalCheck | None = None) -> CommandQueue:
        if self._session is None or self._loop is None:
            raise RuntimeError("serve_commands() needs an open bus (async with)")
        p = self.params
        served = _Served(vehicle, CommandQueue(p.command_queue_size, self._counters), check_goal,
                         TokenBucket(p.command_rate_hz, p.command_burst, time.monotonic()),
                         since_s=time.monotonic())
        for kind in schema.COMMAND_KINDS:

            def on_query(query: zenoh.Query, kind: schema.CommandKind = kind) -> None:
                self._admit(query, served, kind)

            key = schema.command_key(vehicle, kind)
            self._queryables.append(self._session.declare_queryable(key, on_query))
        return served.inbox

    def _admit(self, query: zenoh.Query, served: _Served, kind: schema.CommandKind) -> None:
        """zenoh's thread: refuse what needs nothing of the loop, hand the rest over."""
        vehicle, p = served.vehicle, self.params
        data = schema.decode_command(query.payload.to_bytes() if query.payload else None)
        if isinstance(data, schema.Rejection):
            self._reply(query, vehicle, kind, data)
            return
        request_id = data.get("request_id")
        if not isinstance(request_id, str) or len(request_id) > schema.MAX_REQUEST_ID_CHARS:
            request_id = ""
        if self._verifier is not None:
            problem = self._verifier.problem(schema.command_key(vehicle, kind), data,
                                             time.time())
            if problem is not None:
                self._reply(query, vehicle, kind, schema.Rejection(problem, request_id),
                            counter="commands_unauthenticated")
                self._alarm(served, problem)
                return
        if not served.bucket.take(time.monotonic()):
            reason = (f"rate limited: at most {p.command_rate_hz:g} commands a second "
                      f"(burst {p.command_burst})")
            self._reply(query, vehicle, kind, schema.Rejection(reason, request_id),
                        counter="commands_rate_limited")
            return
        with self._lock:
            busy = served.in_flight >= p.command_queue_size
            served.in_flight += 0 if busy else 1
        if busy:
            self._reply(query, vehicle, kind, schema.Rejection(
                f"busy: {served.in_flight} commands are being handled", request_id))
            return
        assert self._loop is not None
        try:
            self._loop.call_soon_threadsafe(self._answer, query, served, kind, data)
        except RuntimeError:  # the loop is closed: the ground station is stopping
            self._reply(query, vehicle, kind, schema.Rejection("shutting down", request_id))

    def _answer(self, query: zenoh.Query, served: _Served, kind: schema.CommandKind,
                data: JsonObject) -> None:
        with self._lock:
            served.in_flight -= 1
        verdict = schema.command_from(kind, served.vehicle, data)
        if not isinstance(verdict, schema.Rejection):
            reason = None
            if isinstance(verdict, OperatorGoal) and served.check_goal is not None:
                reason = served.check_goal(verdict)
            if reason is None:
                reason = served.inbox.offer(verdict)
            if reason is not None:
                verdict = schema.Rejection(reason, verdict.request_id)
        self._reply(query, served.vehicle, kind, verdict)

    def _alarm(self, served: _Served, problem: str) -> None:
        """zenoh's thread: note a refused credential; one event a second says how many."""
        with self._lock:
            served.unreported += 1
            served.last_problem = problem
            if served.alarm_scheduled:
                return
            served.alarm_scheduled = True
        assert self._loop is not None
        with contextlib.suppress(RuntimeError):  # the loop is closed: nobody to tell
            self._loop.call_soon_threadsafe(self._raise_alarm, served)

    def _raise_alarm(self, served: _Served) -> None:
        now_s = time.monotonic()
        wait_s = served.alarm_at_s + ALARM_PERIOD_S - now_s
        if wait_s > 0:
            assert self._loop is not None
            self._loop.call_later(wait_s, self._raise_alarm, served)
            return
        with self._lock:
            count, problem = served.unreported, served.last_problem
            served.unreported, served.alarm_scheduled = 0, False
        served.alarm_at_s = now_s
        log.warning("%d command(s) for %s refused: %s", count, served.vehicle, problem)
        self.publish(schema.topic_key(served.vehicle, "events"), schema.event_payload(
            vehicle=served.vehicle, time_s=now_s - served.since_s, unix_time_s=time.time(),
            kind="command", message=f"{count} command(s) refused: {problem}",
            details={"refused": count, "reason": problem, "unauthenticated": True}))

    def _reply(self, query: zenoh.Query, vehicle: str, kind: schema.CommandKind,
               verdict: OperatorCommand | schema.Rejection, counter: str = "") -> None:
        """Answer `query` (on either thread); count it."""
        accepted = not isinstance(verdict, schema.Rejection)
        reason = "" if isinstance(verdict, OperatorCommand) else verdict.reason
        with self._lock:
            if accepted:
                self._counters.commands_accepted += 1
            elif counter != "commands_rate_limited":
                self._counters.commands_rejected += 1
            if counter:
                setattr(self._counters, counter, getattr(self._counters, counter) + 1)
        if not accepted and counter != "commands_rate_limited":
            log.info("command %s for %s rejected: %s", kind, vehicle, reason)
        reply = schema.reply_payload(vehicle=vehicle, command=kind, accepted=accepted,
                                     reason=reason, request_id=verdict.request_id)
        try:
            query.reply(schema.command_key(vehicle, kind), schema.to_json(reply),
                        encoding=zenoh.Encoding.APPLICATION_JSON)
        except zenoh.ZError as exc:
            log.warning("reply to %s command failed: %s", kind, exc)
        finally:
            query.drop()  # type: ignore[no-untyped-call]


ALARM_PERIOD_S = 1.0  # refused credentials are reported at most this often


@dataclass(slots=True)
class _Served:
    """One vehicle's command keys: its queue, its goal check, its rate, its refusals."""

    vehicle: str
    inbox: CommandQueue
    check_goal: GoalCheck | None
    bucket: TokenBucket
    since_s: float  # monotonic: event times count from here
    in_flight: int = 0  # handed to the loop, not answered yet
    unreported: int = 0  # credential refusals not yet in an event
    last_problem: str = ""
    alarm_scheduled: bool = False
    alarm_at_s: float = field(default=-ALARM_PERIOD_S)
