"""Known and unknown obstacles: plan, move, sense, re-plan from where the agent is (Fig. 8).

The agent plans over the obstacles it knows, then moves along the designed path one
waypoint at a time. At every waypoint it senses: an unknown obstacle whose raw box is within
`sensing_range_m` becomes known. If a newly known obstacle's safety region meets the rest of
the current path (`path_blocked`), the agent re-plans from where it is, and the re-plan is
counted. The flown path is the concatenation of what was flown of each plan. Every flown step
is also checked against the true map, so an obstacle sensed too late shows as `collision`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.planning.geometry import (
    Array,
    BoxLike,
    Point,
    RoomLike,
    as_points,
    box_distance,
    boxes_array,
    path_length_m,
    segment_box_distance,
)
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.outcome import Outcome
from groundstation.planning.params import Method, PlannerParams
from groundstation.planning.planner import PlanResult, plan_path


def path_blocked(path: Sequence[Point] | Array, obstacle: BoxLike, margin_m: float) -> bool:
    """Whether the polyline `path` comes closer than `margin_m` to `obstacle` (enters its
    safety region): the test that turns a newly sensed obstacle into a re-plan."""
    return path_blocked_by_any(path, (obstacle,), margin_m)


def path_blocked_by_any(path: Sequence[Point] | Array, obstacles: Sequence[BoxLike],
                        margin_m: float) -> bool:
    """`path_blocked` by any of `obstacles`, their distances found in one go (the flight
    core's check on a tick that sensed something)."""
    if not obstacles:
        return False
    points = as_points(path)
    boxes = boxes_array(obstacles)
    if len(points) == 1:
        return bool(box_distance(points, boxes).min() < margin_m)
    return bool(segment_box_distance(points[:-1], points[1:], boxes).min() < margin_m)


@dataclass(frozen=True)
class Navigation:
    """A whole run through a partly known room.

    `path` is what the agent flew; `plans` every designed path in order (the first over the
    initially known obstacles); `replan_points` where each re-plan started; `sensed` the
    indices (into the unknown obstacles) that became known, in order of discovery.
    """

    outcome: Outcome
    path: tuple[Point, ...]
    plans: tuple[PlanResult, ...]
    replan_points: tuple[Point, ...]
    sensed: tuple[int, ...]
    reason: str
    min_clearance_m: float

    @property
    def reached(self) -> bool:
        return self.outcome == "reached"

    @property
    def replans(self) -> int:
        return len(self.replan_points)

    @property
    def steps(self) -> int:
        return max(len(self.path) - 1, 0)

    @property
    def path_length_m(self) -> float:
        return path_length_m(as_points(self.path))


def navigate(
    room: RoomLike,
    known_obstacles: Sequence[BoxLike],
    unknown_obstacles: Sequence[BoxLike],
    start: Point,
    goal: Point,
    params: PlannerParams,
    sensing_range_m: float,
    method: Method | None = None,
) -> Navigation:
    """Run Fig. 8's loop from `start` to `goal`; see the module docstring."""
    margin, spacing = params.safety_margin_m, params.obstacle_spacing_m
    unknown_boxes = boxes_array(unknown_obstacles)
    truth = Workspace.build(room, [*known_obstacles, *unknown_obstacles], margin, spacing)
    known = list(known_obstacles)
    sensed: list[int] = []

    def sense(at: Array) -> list[int]:
        """Newly seen unknown obstacles from `at`; they join `known` and `sensed`."""
        if len(unknown_boxes) == 0:
            return []
        near = box_distance(at[None, :], unknown_boxes)[0] <= sensing_range_m
        new = [int(i) for i in np.flatnonzero(near) if int(i) not in sensed]
        sensed.extend(new)
        known.extend(unknown_obstacles[i] for i in new)
        return new

    position = np.array(start, dtype=float)
    flown: list[Point] = [(float(position[0]), float(position[1]))]
    plans: list[PlanResult] = []
    replan_points: list[Point] = []
    sense(position)
    while True:
        # Each re-plan repairs the plan it replaces (the obstacles known only grow).
        plan = plan_path(room, known, flown[-1], goal, params, method,
                         previous=plans[-1] if plans else None)
        plans.append(plan)
        waypoints = as_points(plan.waypoints)
        for k in range(1, len(waypoints)):
            if not truth.segments_clear(waypoints[k - 1:k], waypoints[k:k + 1])[0]:
                return _finish("collision", flown, plans, replan_points, sensed,
                               "flew into the safety region of an obstacle not yet sensed", truth)
            flown.append(plan.waypoints[k])
            new = sense(waypoints[k])
            if any(path_blocked(waypoints[k:], unknown_obstacles[i], margin) for i in new):
                replan_points.append(plan.waypoints[k])
                break  # and plan again from here
        else:
            return _finish(plan.outcome, flown, plans, replan_points, sensed, plan.reason, truth)


def _finish(
    outcome: Outcome,
    flown: list[Point],
    plans: list[PlanResult],
    replan_points: list[Point],
    sensed: list[int],
    reason: str,
    truth: Workspace,
) -> Navigation:
    return Navigation(outcome, tuple(flown), tuple(plans), tuple(replan_points), tuple(sensed),
                      reason, truth.raw_clearance(as_points(flown)))
