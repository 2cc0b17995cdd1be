"""What goes into one control tick and what comes out of it: plain values, no behaviour.

The runtime gathers a `TickInputs` (everything that arrived since the previous tick), the
pure `FlightCore` turns it into a `TickOutput`: what to do (the command to send, a link
request, the events, whether the flight is over) and a `TickSnapshot`, the frozen picture of
the tick (estimate, telemetry, verdict, phase, goal, path, follower figures, the obstacles
when they changed). The runtime builds the flight log's tick record
(`runtime.records.tick_record`), the bus's state payload (`bus.schema.state_report`) and the
live display line from the snapshot, each in one place, and never reads the core's state.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from groundstation.control.follower import FollowerStatus
from groundstation.flight.estimator import Estimate
from groundstation.flight.events import FlightEvent
from groundstation.flight.moving import MovingObstacle, PeerObservation
from groundstation.flight.navigator import DesignedPath, PlanAnswer, PlanRequest
from groundstation.flight.obstacle_map import Box
from groundstation.flight.safety import Verdict
from groundstation.localization.fix import Fix
from groundstation.planning.geometry import Point
from groundstation.planning.moving_obstacles import Track
from groundstation.types import Command, OperatorCommand, RangeReading, Telemetry

Request = Literal["takeoff", "land", "emergency"]


class Phase(enum.StrEnum):
    """The flight's phases (published as `phase` on the bus and in the log)."""

    CHECKS = "checks"  # on the ground: fresh telemetry, camera frames, battery
    TAKEOFF = "takeoff"  # the link's take-off call is running
    ALTITUDE = "altitude"  # climbing to the mission altitude, waiting for a tile fix
    FOLLOW = "follow"  # flying the designed path (compensation + PD), re-planning
    HOVER = "hover"  # arrived: holding the goal before landing
    NO_PATH = "no_path"  # no path (or no progress): hovering, waiting for a new goal
    ABORT = "abort"  # an operator abort: hovering, then landing
    LANDING = "landing"  # the link's land call is running
    HANDED_OVER = "handed_over"  # a pilot took the vehicle over: no commands, logged until down
    LANDED = "landed"  # the flight is over


AIRBORNE = frozenset({Phase.TAKEOFF, Phase.ALTITUDE, Phase.FOLLOW, Phase.HOVER, Phase.NO_PATH,
                      Phase.ABORT, Phase.LANDING, Phase.HANDED_OVER})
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
    plans: Sequence[PlanAnswer] = ()  # plans designed beside the tick (`TickOutput.plan`)
    peers: Sequence[PeerObservation] = ()  # other vehicles' states heard on the bus
    peer_rejections: Sequence[str] = ()  # ... and what was wrong with those refused


@dataclass(frozen=True, slots=True)
class ObstacleUpdate:
    """The obstacle map after a change: the scenario's known boxes and those sensed so far."""

    revision: int  # 1 for the first change
    known: tuple[Box, ...]
    sensed: tuple[Box, ...]


@dataclass(frozen=True, slots=True)
class Tracked:
    """Something that moves, as the planner avoided it this tick, and its prediction."""

    obstacle: MovingObstacle
    track: Track  # where it is expected over the horizon (`[runtime.traffic]`)


@dataclass(frozen=True, slots=True)
class TickSnapshot:
    """How the flight stood at the end of one tick."""

    now_s: float  # the tick's time on the runtime's clock
    start_s: float  # when the flight started, on the same clock
    phase: Phase
    verdict: Verdict  # the safety supervisor's, as of this tick
    telemetry: Telemetry | None  # the newest finite sample so far
    telemetry_samples: int  # samples that arrived for this tick
    fixes: tuple[FixReport, ...]  # the frames read for this tick
    ranges: int  # range sweeps that arrived for this tick
    estimate: Estimate | None  # at `now_s`: computed once per tick
    path: DesignedPath | None  # the current designed path
    goal: Point
    follower: FollowerStatus | None  # in FOLLOW and HOVER only
    obstacles: ObstacleUpdate | None  # only when the sensed obstacles changed this tick
    moving: tuple[Tracked, ...] = ()  # peers and range tracks, as predicted from now

    @property
    def t_s(self) -> float:
        """Seconds since the flight started."""
        return self.now_s - self.start_s

    @property
    def path_error_m(self) -> float | None:
        """The distance from the designed path; None without a path or a finite one."""
        status = self.follower
        if status is None or not math.isfinite(status.path_error_m):
            return None
        return status.path_error_m


@dataclass(frozen=True, slots=True)
class TickOutput:
    """What the runtime does after the tick, and the tick's snapshot."""

    command: Command | None  # send this now; None: send nothing (on the ground)
    request: Request | None  # start this link request (take-off, land)
    events: tuple[FlightEvent, ...]
    path_changed: bool  # `snapshot.path` is new this tick
    newest_fix_capture_s: float | None  # capture time of the newest fix used this tick
    done: bool  # the flight is over: stop the loop
    snapshot: TickSnapshot
    plan: PlanRequest | None = None  # design this beside the tick, answer in `plans`

    @property
    def obstacles_changed(self) -> bool:
        return self.snapshot.obstacles is not None


@dataclass(frozen=True, slots=True)
class FlightSummary:
    """How the flight ended, from the core's side (the flight log's `end` record)."""

    start_s: float
    outcome: str | None
    reached: bool
    phase: Phase
    replans: int  # re-plans for sensed obstacles
    takeoff_t_s: float | None  # since the flight started
    landed_t_s: float | None
    counters: Mapping[str, int]  # what the core dropped or replaced
    estimator_rejected: int
    map_hits_ignored: int
