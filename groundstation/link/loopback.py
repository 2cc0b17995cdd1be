"""An in-memory link pair: a `DroneLink` for the ground station and its far end, the vehicle.

`loopback_pair()` gives (`LoopbackLink`, `LoopbackVehicle`). Whatever the vehicle publishes
(telemetry, frames, range sweeps, answers) crosses the *downlink*, whatever the ground station
sends (motion commands, take-off / land / emergency requests) crosses the *uplink*; each
direction has its own `Impairment` (loss, random or in bursts, latency with jitter, which
reorders, and duplicates), drawn from its own generator seeded from `seed`, so a run is
reproducible.
Impairments can be changed while running (`link.uplink.impairment = Impairment(loss=1.0)`
cuts that direction). Time is a `Clock`, so the pair runs in lockstep as well as in real time.

The link behaves like the real adapters: entering waits for the vehicle to be heard
(`connect_timeout_s`), `connected` turns False after `link_loss_s` without anything from the
vehicle, take-off and landing wait for the vehicle's answer (the request sent again until
answered) and then for the flight state, a non-finite command is sent as HOVER and counted.
"""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
import math
import random
from collections.abc import AsyncIterator, Callable, Mapping
from dataclasses import dataclass, fields
from typing import Generic, Literal, Self, TypeVar

from groundstation.config import require
from groundstation.errors import CommandDeniedError, LinkTimeoutError
from groundstation.link.counters import overwritten_counters
from groundstation.link.streams import MailboxStreams
from groundstation.link.tasks import LinkTasks
from groundstation.link.tlog import TlogWriter
from groundstation.link.waiting import EventLoopClock, wait_for_flight_state, within
from groundstation.mailbox import Mailbox
from groundstation.ports import Clock
from groundstation.types import (
    CameraFrame,
    Command,
    FlightState,
    RangeReading,
    Telemetry,
    limited_command,
)

T = TypeVar("T")

RequestKind = Literal["takeoff", "land", "emergency"]


@dataclass(frozen=True, slots=True)
class Impairment:
    """What one direction of the pair does to each item it carries."""

    loss: float = 0.0  # probability an item is dropped
    latency_s: float = 0.0
    jitter_s: float = 0.0  # extra delay, uniform in [0, jitter_s]: reorders items
    duplicate: float = 0.0  # probability an item is delivered twice
    # Bursty loss (Gilbert-Elliott): per item, the channel turns bad with `burst_start` and
    # good again with `burst_end`; while bad it drops with `burst_loss` instead of `loss`.
    burst_start: float = 0.0
    burst_end: float = 1.0
    burst_loss: float = 1.0

    def __post_init__(self) -> None:
        for key in ("loss", "duplicate", "burst_start", "burst_end", "burst_loss"):
            require(0.0 <= getattr(self, key) <= 1.0, key, "must be a probability in [0, 1]")
        for key in ("latency_s", "jitter_s"):
            value = getattr(self, key)
            require(math.isfinite(value) and value >= 0.0, key, "must be >= 0")


@dataclass(slots=True)
class ChannelCounters:
    sent: int = 0
    dropped: int = 0
    duplicated: int = 0
    delivered: int = 0


class ImpairedChannel(Generic[T]):
    """Carries items one way, applying an `Impairment`; `run()` delivers delayed items."""

    def __init__(self, deliver: Callable[[T], None], impairment: Impairment, clock: Clock,
                 rng: random.Random) -> None:
        self.impairment = impairment
        self.counters = ChannelCounters()
        self._deliver = deliver
        self._clock = clock
        self._rng = rng
        self._queue: list[tuple[float, int, T]] = []  # (due_s, order, item), a heap
        self._order = itertools.count()
        self._wake = asyncio.Event()
        self._bad = False  # in a loss burst

    def send(self, item: T) -> None:
        imp = self.impairment
        self.counters.sent += 1
        if imp.burst_start > 0.0:
            self._bad = self._rng.random() < (1.0 - imp.burst_end if self._bad
                                              else imp.burst_start)
        if self._rng.random() < (imp.burst_loss if self._bad else imp.loss):
            self.counters.dropped += 1
            return
        copies = 1
        if self._rng.random() < imp.duplicate:
            self.counters.duplicated += 1
            copies = 2
        for _ in range(copies):
            delay_s = imp.latency_s + self._rng.uniform(0.0, imp.jitter_s)
            if delay_s == 0.0:
                self._hand_over(item)
            else:
                due_s = self._clock.now_s() + delay_s
                heapq.heappush(self._queue, (due_s, next(self._order), item))
                self._wake.set()

    def _hand_over(self, item: T) -> None:
        self.counters.delivered += 1
        self._deliver(item)

    async def run(self) -> None:
        """Deliver delayed items at their due time, for ever (cancel to stop)."""
        while True:
            self._wake.clear()
            if not self._queue:
                await self._wake.wait()
                continue
            due_s = self._queue[0][0]
            if self._clock.now_s() >= due_s:
                self._hand_over(heapq.heappop(self._queue)[2])
                continue
            # Sleep until the head is due, or until an earlier item arrives.
            with contextlib.suppress(TimeoutError):
                await within(self._clock, due_s, self._wake.wait())


@dataclass(frozen=True, slots=True)
class LinkRequest:
    """A take-off, land or emergency request on its way to the vehicle."""

    kind: RequestKind
    request_id: int


@dataclass(frozen=True, slots=True)
class _Answer:
    request_id: int
    accepted: bool
    reason: str


@dataclass(frozen=True, slots=True)
class _Heartbeat:
    pass


Downlink = Telemetry | CameraFrame | RangeReading | _Answer | _Heartbeat
Uplink = Command | LinkRequest


@dataclass(frozen=True, slots=True)
class LoopbackParams:
    connect_timeout_s: float = 5.0
    link_loss_s: float = 3.5
    request_resend_s: float = 0.5  # an unanswered take-off / land / emergency is sent again

    def __post_init__(self) -> None:
        for key in ("connect_timeout_s", "link_loss_s", "request_resend_s"):
            require(getattr(self, key) > 0, key, "must be positive")


class LoopbackVehicle:
    """The vehicle's end of the pair: publish what the drone senses, read what it is told."""

    def __init__(self) -> None:
        self.downlink: ImpairedChannel[Downlink]  # set by loopback_pair
        self.on_command: Callable[[Command], None] | None = None  # sees every command
        self._last_command: Command | None = None
        self._requests: asyncio.Queue[LinkRequest] = asyncio.Queue()
        self.commands_received = 0
        # The .tlog the vehicle's end keeps of the traffic, when it keeps one: its counters
        # are the link's, as the MAVLink adapter's are (`tlog_frames`, `tlog_frames_lost`).
        self.tlog: TlogWriter | None = None

    def publish_telemetry(self, sample: Telemetry) -> None:
        self.downlink.send(sample)

    def publish_frame(self, frame: CameraFrame) -> None:
        self.downlink.send(frame)

    def publish_ranges(self, sweep: RangeReading) -> None:
        self.downlink.send(sweep)

    def heartbeat(self) -> None:
        """Say "still here" without data (any published item does as well)."""
        self.downlink.send(_Heartbeat())

    def answer(self, request: LinkRequest, *, accepted: bool, reason: str = "") -> None:
        """Answer a request; a refusal's `reason` reaches the ground station's error."""
        self.downlink.send(_Answer(request.request_id, accepted, reason))

    @property
    def last_command(self) -> Command | None:
        """The newest motion command received (what a simulated autopilot applies)."""
        return self._last_command

    async def next_request(self) -> LinkRequest:
        return await self._requests.get()

    def _receive(self, item: Uplink) -> None:
        if isinstance(item, LinkRequest):
            self._requests.put_nowait(item)
        else:
            self.commands_received += 1
            self._last_command = item
            if self.on_command is not None:
                self.on_command(item)


class LoopbackLink(MailboxStreams):
    """The ground station's end of the pair: a `DroneLink`."""

    def __init__(self, vehicle: LoopbackVehicle, *, clock: Clock, uplink: Impairment,
                 downlink: Impairment, seed: int, params: LoopbackParams) -> None:
        super().__init__()
        self.params = params
        self._clock = clock
        # One generator per direction: the traffic one way never shifts the other's draws.
        self.uplink: ImpairedChannel[Uplink] = ImpairedChannel(
            vehicle._receive, uplink, clock, random.Random(f"{seed}/uplink"))
        self.downlink: ImpairedChannel[Downlink] = ImpairedChannel(
            self._receive, downlink, clock, random.Random(f"{seed}/downlink"))
        vehicle.downlink = self.downlink
        self._vehicle = vehicle
        self._frames: Mailbox[CameraFrame] = Mailbox.latest_value("frames")
        self._answers: dict[int, asyncio.Future[_Answer]] = {}
        self._request_ids = itertools.count(1)
        self._heard = asyncio.Event()
        self._last_heard_s = -math.inf
        self._connected = False
        self._tasks = LinkTasks("loopback")
        self._tx_nan_zeroed = 0
        self._tx_clamped = 0

    async def __aenter__(self) -> Self:
        for name, run in (("uplink", self.uplink.run), ("downlink", self.downlink.run),
                          ("watchdog", self._watchdog)):
            self._tasks.spawn(run(), name)
        deadline_s = self._clock.now_s() + self.params.connect_timeout_s
        try:
            await within(self._clock, deadline_s, self._heard.wait())
        except TimeoutError:
            await self._close()
            raise LinkTimeoutError(f"loopback: the vehicle sent nothing within "
                                   f"{self.params.connect_timeout_s:g} s") from None
        except BaseException:
            await self._close()
            raise
        return self

    async def _close(self) -> None:
        await self._tasks.stop()
        for mailbox in (self._telemetry, self._frames, self._ranges):
            mailbox.close()
        self._connected = False

    def frames(self) -> AsyncIterator[CameraFrame]:
        return self._frames.stream()


    def send_command(self, cmd: Command) -> None:
        safe = limited_command(cmd)
        if not cmd.is_finite():
            self._tx_nan_zeroed += 1
        elif safe != cmd:
            self._tx_clamped += 1
        self.uplink.send(safe)

    async def takeoff(self, *, timeout: float) -> None:
        deadline_s = self._clock.now_s() + timeout
        await self._request("takeoff", deadline_s)
        await wait_for_flight_state(self._telemetry, FlightState.FLYING, action="take-off",
                                    clock=self._clock, deadline_s=deadline_s)

    async def land(self, *, timeout: float) -> None:
        deadline_s = self._clock.now_s() + timeout
        await self._request("land", deadline_s)
        await wait_for_flight_state(self._telemetry, FlightState.LANDED, action="landing",
                                    clock=self._clock, deadline_s=deadline_s)

    async def emergency(self, *, timeout: float) -> None:
        await self._request("emergency", self._clock.now_s() + timeout)

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def counters(self) -> Mapping[str, int]:
        merged = {"tx_nan_zeroed": self._tx_nan_zeroed, "tx_clamped": self._tx_clamped,
                  **overwritten_counters(self._telemetry, self._frames, self._ranges)}
        for name, channel in (("uplink", self.uplink), ("downlink", self.downlink)):
            for f in fields(channel.counters):
                merged[f"{name}_{f.name}"] = getattr(channel.counters, f.name)
        if self._vehicle.tlog is not None:
            merged |= self._vehicle.tlog.counters()
        return merged

    async def _request(self, kind: RequestKind, deadline_s: float) -> None:
        """Send the request until answered, like a COMMAND_LONG resent until its ACK: a lossy
        uplink (or downlink) must not cost the take-off."""
        request = LinkRequest(kind, next(self._request_ids))
        answer: asyncio.Future[_Answer] = asyncio.get_running_loop().create_future()
        self._answers[request.request_id] = answer
        try:
            while not answer.done():
                self.uplink.send(request)
                resend_s = min(deadline_s, self._clock.now_s() + self.params.request_resend_s)
                with contextlib.suppress(TimeoutError):
                    await within(self._clock, resend_s, asyncio.shield(answer))
                if not answer.done() and self._clock.now_s() >= deadline_s:
                    raise LinkTimeoutError(f"loopback: {kind} not answered in time")
            reply = answer.result()
        finally:
            del self._answers[request.request_id]
        if not reply.accepted:
            raise CommandDeniedError(f"{kind} refused by the vehicle: {reply.reason or 'denied'}")

    def _receive(self, item: Downlink) -> None:
        self._last_heard_s = self._clock.now_s()
        self._connected = True
        self._heard.set()
        if isinstance(item, Telemetry):
            self._telemetry.put(item)
        elif isinstance(item, CameraFrame):
            self._frames.put(item)
        elif isinstance(item, RangeReading):
            self._ranges.put(item)
        elif isinstance(item, _Answer):
            waiting = self._answers.get(item.request_id)
            if waiting is not None and not waiting.done():  # duplicates answer once
                waiting.set_result(item)

    async def _watchdog(self) -> None:
        period_s = self.params.link_loss_s / 4
        while True:
            await self._clock.sleep_until(self._clock.now_s() + period_s)
            silent_s = self._clock.now_s() - self._last_heard_s
            if self._connected and silent_s > self.params.link_loss_s:
                self._connected = False


def loopback_pair(*, clock: Clock | None = None, uplink: Impairment | None = None,
                  downlink: Impairment | None = None, seed: int = 0,
                  params: LoopbackParams | None = None) -> tuple[LoopbackLink, LoopbackVehicle]:
    """A connected pair; impairments default to a perfect wire, the clock to real time."""
    vehicle = LoopbackVehicle()
    link = LoopbackLink(vehicle, clock=clock or EventLoopClock(), uplink=uplink or Impairment(),
                        downlink=downlink or Impairment(), seed=seed,
                        params=params or LoopbackParams())
    return link, vehicle

