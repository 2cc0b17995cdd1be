"""Ports: the interfaces the runtime sees. Protocols only, no behaviour.

Adapters implement them at the edges (MAVLink over UDP, AR.Drone over UDP/TCP, the in-process
loopback, the zenoh bus); the runtime depends on these and never on an adapter. Every call
that waits on the network takes a keyword-only `timeout` in seconds and raises
`LinkTimeoutError` when it runs out, never hangs.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable, Mapping
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

from groundstation.flight.moving import PeerObservation
from groundstation.planning.geometry import RoomLike
from groundstation.types import (
    CameraFrame,
    Command,
    OperatorCommand,
    OperatorGoal,
    RangeReading,
    Telemetry,
)

JsonObject = Mapping[str, object]
"""A JSON-serialisable object (str keys; values str, int, float, bool, None, lists, objects)."""


class AsyncResource(Protocol):
    """Something opened with `async with`: entering opens it, leaving closes it."""

    async def __aenter__(self) -> Self: ...

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


class DroneLink(AsyncResource, Protocol):
    """A connection to one drone, used as `async with link: ...`.

    Entering connects (and raises `LinkTimeoutError` when the drone is not heard within the
    link's connect timeout); leaving stops every background task and ends every stream.

    Streams have latest-value semantics: an iterator yields the newest value it has not seen
    yet and skips the ones that were overwritten meanwhile (the link counts them), so a slow
    consumer always works on fresh data. Each call returns an independent iterator; it ends
    when the link closes.
    """

    def telemetry(self) -> AsyncIterator[Telemetry]:
        """Telemetry samples, newest first-come (see the class note)."""
        ...

    def frames(self) -> AsyncIterator[CameraFrame]:
        """Bottom-camera frames, decoded by their first reader (`CameraFrame.image`); a
        broken one is counted by the link and reads as None, or is skipped."""
        ...

    def ranges(self) -> AsyncIterator[RangeReading]:
        """Range-sensor sweeps (obstacle sensing), body-relative."""
        ...

    def send_command(self, cmd: Command) -> None:
        """Send one normalized motion command now; never blocks, never raises for bad values.

        A non-finite command is sent as HOVER and counted; components are clamped to [-1, 1].
        The caller is the rate source (the control tick). A link whose drone needs a faster
        keep-alive (the AR.Drone's watchdog) repeats the latest command itself, and sends
        hover once the caller has been silent too long.
        """
        ...

    async def takeoff(self, *, timeout: float) -> None:
        """Take off; return once the drone reports it is flying.

        Raises `CommandDeniedError` when the drone refuses, `LinkTimeoutError` when it does
        not answer or does not reach the air within `timeout` seconds.
        """
        ...

    async def land(self, *, timeout: float) -> None:
        """Land where it is; return once the drone reports it is on the ground."""
        ...

    async def emergency(self, *, timeout: float) -> None:
        """Stop the motors now (the drone falls); return once the drone confirmed it."""
        ...

    @property
    def connected(self) -> bool:
        """False from the moment the drone has been silent for the link-loss time."""
        ...

    @property
    def counters(self) -> Mapping[str, int]:
        """A snapshot of every counter the link keeps (inputs, rejections, drops)."""
        ...


@runtime_checkable
class VisionSink(Protocol):
    """A link whose vehicle estimates its own position and takes the ground station's for it
    (MAVLink: VISION_POSITION_ESTIMATE, as external vision feeds ArduPilot's and PX4's EKF)."""

    def send_position(self, time_s: float, x_m: float, y_m: float, altitude_m: float,
                      yaw_rad: float, quality: float) -> None:
        """Forward one room-frame position taken at `time_s` (our monotonic clock), trusted
        as a tile fix of `quality` (0..1); never blocks."""
        ...


class Clock(Protocol):
    """Monotonic time, real or simulated (a lockstep clock advances only when told)."""

    def now_s(self) -> float:
        """Seconds on a monotonic clock."""
        ...

    async def sleep_until(self, deadline_s: float) -> None:
        """Return at `deadline_s` (at once if it has passed); absolute, so errors never add up."""
        ...


GoalCheck = Callable[[OperatorGoal], str | None]
"""Checks an operator goal against what the runtime knows (the room): None or a reason."""


class CommandInbox(Protocol):
    """Operator commands that a bus accepted, oldest first (a bounded FIFO)."""

    def poll(self) -> OperatorCommand | None:
        """The oldest waiting command, or None; never blocks (for the control tick)."""
        ...

    async def get(self) -> OperatorCommand:
        """Wait for the next command."""
        ...


class PeerInbox(Protocol):
    """Other vehicles' `state` and `path` heard on the bus, checked (issue 16's peers)."""

    def poll(self, now_s: float) -> tuple[tuple[PeerObservation, ...], tuple[str, ...]]:
        """The newest observation of each peer heard since the last poll, stamped `now_s`
        (the flight core's clock), and the rejections since then: one message per bad
        payload, naming the peer and what was wrong (NaN, outside the room, impossible
        speed or jump). Never blocks."""
        ...


class Bus(AsyncResource, Protocol):
    """The ground station's publish/command bus (zenoh), used as `async with bus: ...`."""

    def publish(self, key: str, payload: JsonObject) -> None:
        """Queue `payload` for publication on `key`; never blocks (drop-oldest, counted)."""
        ...

    def serve_commands(self, vehicle: str, check_goal: GoalCheck | None = None) -> CommandInbox:
        """Answer the command keys of `vehicle` (goal, land, abort, kill) from now on.

        Each request gets a reply at once: accepted (queued for the runtime), rejected with
        the reason (malformed payload, no valid operator signature, `check_goal`'s verdict,
        queue full) or rate limited.
        """
        ...

    def peers(self, vehicle: str, room: RoomLike) -> PeerInbox:
        """Listen from now on to every other vehicle's `state` and `path` (all but `vehicle`),
        checked against `room` (`groundstation.bus.peers.PeerParser`)."""
        ...

    @property
    def counters(self) -> Mapping[str, int]:
        """A snapshot of the bus counters (published, dropped, commands accepted/rejected)."""
        ...
