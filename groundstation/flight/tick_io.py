"""What goes into one control tick and what comes out of it: plain values, no behaviour.

The asyncio loop gathers a `TickInputs` (everything that arrived since the previous tick),
the pure `Mission` turns it into a `TickOutput` (the command to send, a link request, the
events, the record for the flight log), and the loop carries that out.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

from groundstation.bus.schema import EventKind
from groundstation.localization.localizer import Fix
from groundstation.types import Command, OperatorCommand, RangeReading, Telemetry

Request = Literal["takeoff", "land", "emergency"]


class Phase(enum.StrEnum):
    """The mission's phases (published as `phase` on the bus and in the log)."""

    CHECKS = "checks"  # on the ground: fresh telemetry, camera frames, battery
    TAKEOFF = "takeoff"  # the link's take-off call is running
    ALTITUDE = "altitude"  # climbing to the mission altitude, waiting for a tile fix
    FOLLOW = "follow"  # flying the designed path (compensation + PD), re-planning
    HOVER = "hover"  # arrived: holding the goal before landing
    NO_PATH = "no_path"  # no path (or no progress): hovering, waiting for a new goal
    ABORT = "abort"  # an operator abort: hovering, then landing
    LANDING = "landing"  # the link's land call is running
    LANDED = "landed"  # the mission is over


AIRBORNE = frozenset({Phase.TAKEOFF, Phase.ALTITUDE, Phase.FOLLOW, Phase.HOVER, Phase.NO_PATH,
                      Phase.ABORT, Phase.LANDING})
"""Phases in which the drone may be in the air (take-off and landing included)."""


@dataclass(frozen=True, slots=True)
class FixReport:
    """One camera frame read by the localization: when it was captured and what was read."""

    capture_time_s: float
    frame_sequence: int
    fix: Fix | None  # None: no tile read with certainty
    compute_ms: float  # how long the localization took


@dataclass(frozen=True, slots=True)
class ActionResult:
    """A link request (take-off, land) finished: `ok`, or why not."""

    kind: Request
    ok: bool
    message: str = ""


@dataclass(frozen=True, slots=True)
class TickInputs:
    """Everything that arrived since the previous tick, oldest first."""

    now_s: float
    telemetry: Sequence[Telemetry] = ()
    fixes: Sequence[FixReport] = ()
    ranges: Sequence[RangeReading] = ()
    commands: Sequence[OperatorCommand] = ()
    actions: Sequence[ActionResult] = ()
    frames_received: int = 0  # camera frames received so far (the pre-flight check)
    link_connected: bool = True


@dataclass(frozen=True, slots=True)
class MissionEvent:
    """Something that happened: a phase change, a re-plan, a failsafe, a command, the link."""

    time_s: float  # since the flight started
    kind: EventKind
    message: str
    details: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class TickOutput:
    """What the loop does after the tick."""

    command: Command | None  # send this now; None: send nothing (on the ground)
    request: Request | None  # start this link request (take-off, land)
    events: tuple[MissionEvent, ...]
    path_changed: bool
    obstacles_changed: bool
    record: Mapping[str, object]  # the tick's flight-log record (without the timing)
    newest_fix_capture_s: float | None  # capture time of the newest fix used this tick
    done: bool  # the mission is over: stop the loop
