"""One plan over the obstacles known now: pick the field, add the global layer, follow it.

Methods:
- `pfm`: conventional potential field, eqs. (3)-(4), followed straight to the goal.
- `mpfm`: the paper's modified field, eqs. (5)-(6), followed straight to the goal.
- `mpfm+global`: MPFM following the intermediate goals of the grid route (`global_route`);
  `no_path` when that route does not exist.

Re-planning on sensed obstacles (Fig. 8) is `replanning.navigate`, built on `plan_path`.
Given the `previous` plan to the same goal, `plan_path` repairs it (`route_repair`) when
only obstacles were added, instead of planning from scratch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from groundstation.planning.field_follower import FieldAt, Rejoin, follow_field
from groundstation.planning.geometry import (
    Array,
    BoxLike,
    Point,
    RoomLike,
    as_points,
    boxes_array,
    path_length_m,
    room_array,
)
from groundstation.planning.global_route import GlobalRoute, GridSearch, global_route
from groundstation.planning.mpfm import mpfm_force_hessian
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.outcome import Outcome
from groundstation.planning.params import Method, PlannerParams
from groundstation.planning.pfm import pfm_force_hessian
from groundstation.planning.route_repair import rejoin_previous, repair_route
from groundstation.planning.route_tracker import RouteTracker


@dataclass(frozen=True, eq=False)
class PlanMemory:
    """What a global-layer plan leaves for the next re-plan to reuse. Read-only once made,
    so a plan designed in one thread can be handed to the next one designed in another."""

    workspace: Workspace
    goal: Array
    params: PlannerParams
    search: GridSearch

    def __post_init__(self) -> None:
        for array in (self.workspace.room, self.workspace.boxes, self.workspace.points,
                      self.goal):
            array.flags.writeable = False


@dataclass(frozen=True)
class PlanResult:
    """A designed path: `waypoints` from the start, how it ended, and why.

    `route` holds the vertices of the route the field followed after the start (just the goal
    without the global layer; empty for `no_path`). `grid_length_m` is the length of the
    global layer's grid path (0 when it was not used).
    """

    outcome: Outcome
    waypoints: tuple[Point, ...]
    route: tuple[Point, ...]
    reason: str
    grid_length_m: float = 0.0
    memory: PlanMemory | None = field(default=None, repr=False, compare=False)

    @property
    def reached(self) -> bool:
        return self.outcome == "reached"

    @property
    def steps(self) -> int:
        return max(len(self.waypoints) - 1, 0)

    @property
    def path_length_m(self) -> float:
        return path_length_m(np.array(self.waypoints).reshape(-1, 2))


def _field(method: Method, params: PlannerParams) -> tuple[FieldAt, float]:
    """The field of `method` (position force and Hessian) and its velocity drag 2 rho_v."""
    if method == "pfm":
        return (lambda q, goal, points: pfm_force_hessian(q, goal, points, params)), 0.0
    return ((lambda q, goal, points: mpfm_force_hessian(q, goal, points, params)),
            2.0 * params.rho_v)


def _as_point(array: Array) -> Point:
    return (float(array[0]), float(array[1]))


def _blocked(workspace: Workspace, point: Array, name: str) -> str | None:
    """Why `point` cannot be planned from or to, or None if it is in free space."""
    if not np.all(np.isfinite(point)):
        return f"the {name} is not a finite position"
    if workspace.clearance(point[None, :])[0] < 0.0:
        return (f"the {name} ({point[0]:.3f}, {point[1]:.3f}) is closer than the safety margin "
                "to an obstacle or wall")
    return None


def plan_in_workspace(
    workspace: Workspace, start: Point, goal: Point, params: PlannerParams,
    method: Method | None = None,
) -> PlanResult:
    """`plan_path` over a `Workspace` already built, from scratch (see there)."""
    method = method or params.method
    q0 = np.array(start, dtype=float)
    q_goal = np.array(goal, dtype=float)
    begin = (_as_point(q0),) if np.all(np.isfinite(q0)) else ()
    start_problem = _blocked(workspace, q0, "start")
    if start_problem is not None:
        outcome: Outcome = "no_path" if not begin else "collision"
        return PlanResult(outcome, begin, (), start_problem)
    goal_problem = _blocked(workspace, q_goal, "goal")
    if goal_problem is not None:
        return PlanResult("no_path", begin, (), goal_problem)
    if method != "mpfm+global":
        return _follow(workspace, np.stack([q0, q_goal]), math.inf, 0.0, method, params)
    found = global_route(workspace, q0, q_goal, params)
    if found is None:
        return PlanResult("no_path", begin, (), "no collision-free route to the goal")
    return _follow_route(workspace, found, q_goal, params)


def _follow_route(workspace: Workspace, found: GlobalRoute, goal: Array, params: PlannerParams,
                  rejoin: Rejoin | None = None) -> PlanResult:
    """MPFM along a global route, remembering the search for the next re-plan."""
    plan = _follow(workspace, found.vertices, params.lookahead_m, found.grid_length_m,
                   "mpfm+global", params, rejoin)
    if found.search is None:
        return plan
    return replace(plan, memory=PlanMemory(workspace, goal, params, found.search))


def _follow(workspace: Workspace, route: Array, lookahead_m: float, grid_length_m: float,
            method: Method, params: PlannerParams, rejoin: Rejoin | None = None) -> PlanResult:
    tracker = RouteTracker(route, lookahead_m)
    field_at, drag = _field(method, params)
    followed = follow_field(workspace, field_at, drag, tracker, params, rejoin)
    return PlanResult(
        followed.outcome,
        tuple(_as_point(p) for p in followed.points),
        tuple(_as_point(p) for p in tracker.route[1:]),
        followed.reason,
        grid_length_m,
    )


def _repaired(
    previous: PlanResult, room: RoomLike, obstacles: Sequence[BoxLike], start: Point,
    goal: Point, params: PlannerParams, method: Method,
) -> PlanResult | None:
    """The re-plan by repairing `previous` (`route_repair`), or None when that does not
    apply: another goal, room, method or parameters, an obstacle gone or changed, nothing
    new, a start or goal not in free space, a straight route, or no route in the repair."""
    memory = previous.memory
    q0, q_goal = np.array(start, dtype=float), np.array(goal, dtype=float)
    if (memory is None or not previous.reached or method != "mpfm+global"
            or memory.params != params or not np.array_equal(memory.goal, q_goal)
            or not np.array_equal(memory.workspace.room, room_array(room))):
        return None
    old = {tuple(box) for box in memory.workspace.boxes.tolist()}
    boxes = boxes_array(obstacles)
    fresh = [k for k, box in enumerate(boxes.tolist()) if tuple(box) not in old]
    if not fresh or len(boxes) - len(fresh) < len(old):
        return None
    new_boxes = boxes[fresh]
    workspace = memory.workspace.adding(new_boxes)
    see_extra_m = params.route_clearance_m - params.grid_resolution_m / 2.0
    if (_blocked(workspace, q0, "start") is not None
            or _blocked(workspace, q_goal, "goal") is not None
            or workspace.segments_clear(q0[None, :], q_goal[None, :], see_extra_m)[0]):
        return None
    repaired = repair_route(memory.search, workspace, new_boxes, q0, q_goal, params)
    if repaired is None:
        return None
    rejoin = rejoin_previous(workspace, as_points(previous.waypoints), new_boxes,
                             repaired.shared_from_m, params)
    return _follow_route(workspace, repaired.route, q_goal, params, rejoin)


def plan_path(
    room: RoomLike,
    known_obstacles: Sequence[BoxLike],
    start: Point,
    goal: Point,
    params: PlannerParams,
    method: Method | None = None,
    previous: PlanResult | None = None,
) -> PlanResult:
    """Design a path from `start` to `goal` around `known_obstacles` inside `room`.

    `method` defaults to `params.method`. Pure: no I/O, no clock. A start inside a safety
    box gives `collision` (the agent is already too close), a goal there `no_path`; neither
    raises. `previous`, the plan this one replaces, lets a re-plan after newly sensed
    obstacles reuse its search (`route_repair`); it is read, never changed.
    """
    if not all(math.isfinite(v) for b in known_obstacles
               for v in (b.x_m, b.y_m, b.width_m, b.depth_m)):
        return PlanResult("no_path", (), (), "an obstacle has a non-finite corner or size")
    if previous is not None:
        repaired = _repaired(previous, room, known_obstacles, start, goal, params,
                             method or params.method)
        if repaired is not None:
            return repaired
    workspace = Workspace.build(room, known_obstacles, params.safety_margin_m,
                                params.obstacle_spacing_m)
    return plan_in_workspace(workspace, start, goal, params, method)
