"""The flight's map and its designed paths: plan, sense, re-plan (the paper's Fig. 8 in flight).

The navigator knows the room and its known obstacles (red), accumulates the obstacles the
range sensor finds (`ObstacleMap`: black, then orange once sensed) and designs paths with the
planner (`plan_path`, MPFM with the global layer by default). A sensed obstacle that enters
the remaining path's inflated corridor (closer than the safety margin, `path_blocked_by_any`)
makes the path obsolete: the mission re-plans from where the drone is. Things that move
(other vehicles, range tracks) are not in the map: the core re-plans around their
predictions (`moving_boxes`, planning/moving_obstacles.py). Every path is kept with its
revision, reason and time, for the bus, the log and the flight plot; how long the planner
took is read with the `plan_timer` given (none by default: the navigator reads no clock).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from groundstation.flight.moving import MovingObstacle
from groundstation.flight.obstacle_map import Box, ObstacleMap, ObstacleMapParams
from groundstation.flight.range_tracks import SeenClear
from groundstation.planning.geometry import BoxLike, Point
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import PlannerParams
from groundstation.planning.planner import PlanResult, plan_path
from groundstation.planning.replanning import path_blocked_by_any
from groundstation.scenario import Room, Scenario
from groundstation.types import RangeReading

PathReason = Literal["plan", "replan", "goal", "recover", "traffic"]
"""Why a path was designed: "plan" (the first), "replan" (the sensed map changed: an obstacle
in the way, or, from NO_PATH, room freed), "goal" (an operator's new goal), "recover" (from
where a failsafe left the drone) or "traffic"
(around the predictions of moving obstacles and other vehicles): the `reason` of the bus's
path payload."""

PlanTimer = Callable[[], float]
"""A monotonic clock in seconds, read around each plan for its `plan_ms` (the runtime passes
`time.perf_counter`)."""


def no_timer() -> float:
    """The default `PlanTimer`: always 0, so every `plan_ms` is 0 and identical inputs give
    identical paths and events."""
    return 0.0


@dataclass(frozen=True, slots=True)
class DesignedPath:
    """One designed path of the flight."""

    revision: int  # 1 for the first
    time_s: float  # when it was designed, since the flight started
    reason: PathReason
    waypoints: tuple[Point, ...]
    goal: Point
    plan_ms: float  # how long the planner took


@dataclass(frozen=True, slots=True)
class PlanRequest:
    """Everything one plan reads, frozen, so it can be designed beside the tick (`design`)."""

    number: int  # the flight's requests, counted: an answer to an older one is stale
    room: Room
    obstacles: tuple[Box, ...]  # known and sensed when asked
    start: Point
    goal: Point
    planner: PlannerParams
    time_s: float  # since the flight started
    reason: PathReason
    previous: PlanResult | None = None  # the plan accepted last: its search is repaired


@dataclass(frozen=True, slots=True)
class PlanAnswer:
    """A designed plan for `request` and how long the planner took."""

    request: PlanRequest
    result: PlanResult
    plan_ms: float


def design(request: PlanRequest, timer: PlanTimer = no_timer) -> PlanAnswer:
    """Run the planner on `request`: pure, and safe in a worker thread. A start inside the
    safety margin (a box sensed next to the drone, or grown towards it) is first left by
    the shortest way out (`step_out`), then planned from."""
    began_s = timer()
    obstacles = list(request.obstacles)
    result = plan_path(request.room, obstacles, request.start, request.goal,
                       request.planner, previous=request.previous)
    if result.outcome == "collision":
        escape = step_out(Workspace.build(request.room, obstacles,
                                          request.planner.safety_margin_m,
                                          request.planner.obstacle_spacing_m), request.start)
        if escape is not None:
            onward = plan_path(request.room, obstacles, escape, request.goal, request.planner)
            if onward.reached:
                result = dataclasses.replace(onward,
                                             waypoints=(request.start, *onward.waypoints))
    return PlanAnswer(request, result, (timer() - began_s) * 1000.0)


STEP_OUT_MAX_M = 0.3  # a start deeper in the margin than this is not stepped out of
STEP_OUT_STEP_M = 0.01


def step_out(workspace: Workspace, start: Point) -> Point | None:
    """The first point with clearance >= 0 up the clearance's gradient from `start` (the
    way that leaves the margin soonest), or None when it is not within STEP_OUT_MAX_M or
    the start is inside an obstacle itself."""
    here = np.array(start, dtype=float)
    offsets = 1e-4 * np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    for _ in range(round(STEP_OUT_MAX_M / STEP_OUT_STEP_M)):
        c = workspace.clearance(here + offsets)
        gradient = np.array([c[0] - c[1], c[2] - c[3]])
        norm = float(np.hypot(*gradient))
        if norm == 0.0 or workspace.clearance(here[None, :])[0] < -workspace.margin_m:
            return None
        here = here + STEP_OUT_STEP_M * gradient / norm
        if workspace.clearance(here[None, :])[0] >= 0.0:
            return (float(here[0]), float(here[1]))
    return None


class Navigator:
    """Known map, sensed obstacles, the goal and the paths designed so far."""

    def __init__(self, scenario: Scenario, planner: PlannerParams,
                 map_params: ObstacleMapParams, *, plan_timer: PlanTimer = no_timer) -> None:
        self.scenario = scenario
        self.planner = planner
        self._plan_timer = plan_timer
        room = scenario.room
        self.known = tuple(Box(o.x_m, o.y_m, o.width_m, o.depth_m)
                           for o in scenario.known_obstacles)
        self.obstacle_map = ObstacleMap(
            Box(room.x_min_m, room.y_min_m, room.x_max_m - room.x_min_m,
                room.y_max_m - room.y_min_m), self.known, map_params)
        self.sensed: tuple[Box, ...] = ()
        # The predictions of moving obstacles the next plan avoids (the core sets them).
        self.moving_boxes: tuple[Box, ...] = ()
        self.goal: Point = scenario.mission.goal
        self.paths: list[DesignedPath] = []
        self.last_plan: PlanResult | None = None
        self._requests = 0

    @property
    def path(self) -> DesignedPath | None:
        return self.paths[-1] if self.paths else None

    def sense(self, pose: tuple[float, float, float], sweep: RangeReading,
              moving: Sequence[MovingObstacle] = (), turn_radps: float = 0.0) -> bool:
        """Add one range sweep seen from `pose` (x_m, y_m, yaw_rad) while turning at
        `turn_radps`; True when the sensed obstacles changed. Hits on a `moving` obstacle's
        disc (a peer) stay out of the map."""
        if not self.obstacle_map.add_scan(*pose, sweep.hits(), time_s=sweep.time_s,
                                          moving=moving, seen=SeenClear.of(sweep),
                                          turn_radps=turn_radps):
            return False
        self.sensed = tuple(self.obstacle_map.boxes())
        return True

    def tracks(self, now_s: float) -> tuple[MovingObstacle, ...]:
        """The range objects that move (the map's tracks), predicted from `now_s`."""
        return self.obstacle_map.moving(now_s)

    def blocked(self, from_waypoint: int) -> bool:
        """Whether a sensed obstacle enters the corridor of the current path's remainder."""
        current = self.path
        if current is None:
            return False
        remaining = current.waypoints[max(0, from_waypoint):]
        margin = self.planner.safety_margin_m
        return path_blocked_by_any(remaining, self.sensed, margin)

    def blocked_ahead(self, at: Point, from_waypoint: int, lead_m: float) -> bool:
        """Whether a sensed obstacle enters the corridor of the current path within `lead_m`
        ahead of `at`'s nearest point on the path's remainder from `from_waypoint` on (the
        follower's waypoint index may lag the drone; the way from `at` onto it counts)."""
        current = self.path
        if current is None:
            return False
        remaining = current.waypoints[max(0, from_waypoint):]
        nearest, after = _nearest_on(remaining, at)
        ahead, left_m = [at, nearest], lead_m
        for waypoint in remaining[after:]:
            step_m = math.dist(ahead[-1], waypoint)
            if step_m >= left_m:
                share = left_m / step_m
                ahead.append((ahead[-1][0] + share * (waypoint[0] - ahead[-1][0]),
                              ahead[-1][1] + share * (waypoint[1] - ahead[-1][1])))
                break
            ahead.append(waypoint)
            left_m -= step_m
        return path_blocked_by_any(ahead, self.sensed, self.planner.safety_margin_m)

    def plan(self, start: Point, time_s: float, reason: PathReason) -> DesignedPath | None:
        """Design a path from `start` to the goal around every obstacle known now; None (and
        `last_plan` says why) when the planner did not reach the goal."""
        return self.accept(design(self.request(start, time_s, reason), self._plan_timer))

    def request(self, start: Point, time_s: float, reason: PathReason) -> PlanRequest:
        """What `design` needs for a path from `start` to the goal, as the map is now."""
        self._requests += 1
        return PlanRequest(self._requests, self.scenario.room,
                           (*self.known, *self.sensed, *self.moving_boxes), start, self.goal,
                           self.planner, time_s, reason, self.last_plan)

    def accept(self, answer: PlanAnswer) -> DesignedPath | None:
        """Keep a designed plan as the current path; None (and `last_plan` says why) when
        the planner did not reach the goal."""
        result, request = answer.result, answer.request
        self.last_plan = result
        if not result.reached:
            return None
        designed = DesignedPath(len(self.paths) + 1, request.time_s, request.reason,
                                self._to_goal(result.waypoints), request.goal, answer.plan_ms)
        self.paths.append(designed)
        return designed

    def _to_goal(self, waypoints: tuple[Point, ...]) -> tuple[Point, ...]:
        """A reached plan ends within the planner's goal tolerance of the goal; the drone is
        to hover on the goal itself, so the last short step to it is added when it is clear."""
        last = np.array(waypoints[-1])
        goal = np.array(self.goal)
        if np.allclose(last, goal):
            return waypoints
        workspace = self._workspace()
        if workspace.segments_clear(last[None, :], goal[None, :])[0]:
            return (*waypoints, self.goal)
        return waypoints

    def _workspace(self) -> Workspace:
        return Workspace.build(self.scenario.room, [*self.known, *self.sensed],
                               self.planner.safety_margin_m, self.planner.obstacle_spacing_m)

    def body_clearance_m(self, points: np.ndarray, body_radius_m: float) -> np.ndarray:
        """(K,) how far each (x, y) point is from every obstacle known or sensed and every
        wall grown by `body_radius_m` (not by the planner's margin): the room to stop in."""
        clearance: np.ndarray = self._workspace().clearance(
            points, extra_m=body_radius_m - self.planner.safety_margin_m)
        return clearance

    def segment_check(self) -> Callable[[Point, Point], bool]:
        """Whether a straight flight a-b stays outside every safety region, or from inside
        obstacles' regions leaves them (`Workspace.leaves_clear`: a drone a box was sensed
        too close to may still get out of the way), for many segments against the map as
        it is now (its workspace built at the first call, once)."""
        built: list[Workspace] = []

        def free(a: Point, b: Point) -> bool:
            if not built:
                built.append(self._workspace())
            workspace, start, end = built[0], np.array(a, dtype=float), np.array(b, dtype=float)
            if workspace.clearance(start[None, :])[0] < 0.0:
                return workspace.leaves_clear(start, end)
            return bool(workspace.segments_clear(start[None, :], end[None, :])[0])
        return free

    def free(self, x_m: float, y_m: float) -> bool:
        """Whether (x_m, y_m) is outside every safety region (a path may start there)."""
        return bool(self._workspace().clearance(np.array([[x_m, y_m]]))[0] >= 0.0)

    def goal_problem(self, x_m: float, y_m: float) -> str | None:
        """Why (x_m, y_m) cannot be a goal (outside the room, in a safety region), or None."""
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            return "the goal is not a finite position"
        room = self.scenario.room
        if not (room.x_min_m <= x_m <= room.x_max_m and room.y_min_m <= y_m <= room.y_max_m):
            return (f"({x_m:g}, {y_m:g}) is outside the room [{room.x_min_m:g}, "
                    f"{room.x_max_m:g}] x [{room.y_min_m:g}, {room.y_max_m:g}] m")
        if not self.free(x_m, y_m):
            return (f"({x_m:g}, {y_m:g}) is closer than the safety margin "
                    f"({self.planner.safety_margin_m:g} m) to a wall or an obstacle")
        return None

    def sensed_unknown(self) -> tuple[int, ...]:
        """Indices into `scenario.obstacles` of the unknown obstacles sensed so far."""
        return touched_unknown(self.scenario, self.sensed, self.obstacle_map.params.cell_m)


def touched_unknown(scenario: Scenario, sensed: Sequence[BoxLike], slack_m: float,
                    ) -> tuple[int, ...]:
    """Indices into `scenario.obstacles` of the unknown obstacles that a sensed box touches
    (within `slack_m`, a cell of the obstacle map): drawn orange instead of black."""

    def touch(a: BoxLike, b: BoxLike) -> bool:
        return (a.x_m - slack_m <= b.x_m + b.width_m and b.x_m <= a.x_m + a.width_m + slack_m
                and a.y_m - slack_m <= b.y_m + b.depth_m
                and b.y_m <= a.y_m + a.depth_m + slack_m)

    return tuple(i for i, obstacle in enumerate(scenario.obstacles)
                 if not obstacle.known and any(touch(obstacle, box) for box in sensed))


def _nearest_on(waypoints: Sequence[Point], at: Point) -> tuple[Point, int]:
    """The point of the polyline `waypoints` nearest to `at`, and the index of the first
    waypoint after it."""
    if len(waypoints) == 1:
        return waypoints[0], 1
    best: tuple[float, Point, int] | None = None
    for i, (a, b) in enumerate(itertools.pairwise(waypoints)):
        dx, dy = b[0] - a[0], b[1] - a[1]
        span = dx * dx + dy * dy
        s = 0.0 if span == 0 else min(max(((at[0] - a[0]) * dx + (at[1] - a[1]) * dy)
                                          / span, 0.0), 1.0)
        point = (a[0] + s * dx, a[1] + s * dy)
        distance = math.dist(point, at)
        if best is None or distance < best[0]:
            best = (distance, point, i + 1)
    assert best is not None
    return best[1], best[2]
