"""Sharing the room: when to re-plan around things that move, when to hold, who gives way.

Every tick of FOLLOW the remaining path, flown at the cruise speed from where the drone is,
is compared with the predictions of the moving obstacles (other vehicles, range tracks) over
the horizon (`planning.moving_obstacles.first_conflict`). On a conflict the core re-plans
around the predicted discs (at most every `replan_every_s`); a conflict sooner than
`imminent_s` that no new path clears makes the drone hold where it is (never fly into it),
and it goes on once a re-plan finds a path clear of it.

Right-of-way between two vehicles is a total order on their names (`has_way`: the lower name
has it). The prioritised vehicle avoids the other only where it is now (a disc at its place);
the other yields: it avoids the prioritised one's whole predicted corridor (along its
published path), and holds when it cannot. A range track always counts with its prediction.
Deadlocks: a drone that has held for `deadlock_s` re-plans with every peer at its place and
a wider detour (`detour_m`), so two vehicles never wait for each other for ever.

Stepping aside: a drone standing still (held for traffic, hovering on its goal, without a
path) that a range track's prediction comes at, or that a vehicle is already too close to,
moves out of the way (`step_aside`): to the point around it, `STEP_ASIDE_M` away in one of
`STEP_ASIDE_DIRECTIONS` directions and reachable in free space, that keeps farthest from
every prediction over twice the horizon (a place just ahead of what comes is no way out),
and from every vehicle where it is now as well (a vehicle may stop where it is: the place
it is predicted to leave is no place to go). Nobody else moves for a drone that holds: a
person walking across the room does not see it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from groundstation.config import require
from groundstation.flight.moving import MovingObstacle
from groundstation.flight.obstacle_map import Box
from groundstation.flight.peers import peer_name
from groundstation.planning.geometry import Point
from groundstation.planning.moving_obstacles import (
    Conflict,
    MovingParams,
    first_conflict,
    flown,
    has_way,
    least_slack_m,
    slack_m,
    swept_discs,
)

SLACK_M = 0.01  # a square shrunk off the start leaves it this far outside its margin
STEP_ASIDE_M = (0.4, 0.8)  # how far a drone standing in the way of a prediction may step
STEP_ASIDE_DIRECTIONS = 16
STEP_GAIN_M = 0.05  # a place to step to must keep this much farther away than staying


@dataclass(frozen=True, slots=True)
class TrafficParams:
    """`[runtime.traffic]`: the predictions of what moves, and what the drone does about them."""

    horizon_s: float = 3.0  # predictions are compared with our path this far ahead
    step_s: float = 0.25  # ... sampled this often
    k_sigma: float = 2.0  # a prediction's disc grows by k sigma(t)
    sigma_growth_mps: float = 0.05  # its 1-sigma grows this fast with the prediction's age
    max_sigma_m: float = 0.25  # ... up to this (a peer silent for ever still lets us pass)
    replan_every_s: float = 1.0  # re-plans around moving obstacles at most this often
    imminent_s: float = 1.5  # a conflict sooner than this and no path clear of it: hold
    deadlock_s: float = 6.0  # holding this long: every peer at its place, a wider detour
    detour_m: float = 0.2

    def __post_init__(self) -> None:
        for key in ("horizon_s", "step_s", "replan_every_s", "imminent_s", "deadlock_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        for key in ("k_sigma", "sigma_growth_mps", "max_sigma_m", "detour_m"):
            require(getattr(self, key) >= 0, key, "must not be negative")

    def moving(self, body_radius_m: float, safety_margin_m: float) -> MovingParams:
        """The predictions' parameters for a drone of `body_radius_m` flying paths planned
        with `safety_margin_m`."""
        return MovingParams(self.horizon_s, self.step_s, self.k_sigma, self.sigma_growth_mps,
                            self.max_sigma_m, body_radius_m, safety_margin_m)


class Traffic:
    """One vehicle's decisions about the things that move around it."""

    def __init__(self, vehicle: str, moving: MovingParams, params: TrafficParams) -> None:
        self.vehicle = vehicle
        self.moving = moving
        self.params = params
        self.held_s: float | None = None  # holding for a conflict since then
        self.planned_s = -math.inf  # the last re-plan around moving obstacles
        self.stepped_s = -math.inf  # the last step aside

    def as_treated(self, obstacle: MovingObstacle) -> MovingObstacle:
        """A peer we have the way over counts only where it is now; anything else with its
        prediction."""
        name = peer_name(obstacle.key)
        if name is not None and has_way(self.vehicle, name):
            return replace(obstacle, vx_mps=0.0, vy_mps=0.0, intent=())
        return obstacle

    def deadlocked(self, now_s: float) -> bool:
        return self.held_s is not None and now_s - self.held_s >= self.params.deadlock_s

    def conflict(self, ahead: Sequence[Point], speed_mps: float,
                 obstacles: Sequence[MovingObstacle], now_s: float) -> Conflict | None:
        """The soonest conflict of the path `ahead` (from where the drone is) with the
        obstacles as treated, over the horizon."""
        if not obstacles:
            return None
        treated = [self.as_treated(o) for o in obstacles]
        return first_conflict(flown(ahead, speed_mps, self.moving), now_s, treated, self.moving)

    def boxes(self, obstacles: Sequence[MovingObstacle], now_s: float, start: Point,
              goal: Point) -> tuple[Box, ...]:
        """The squares a plan from `start` to `goal` avoids: each obstacle's discs over the
        horizon, as treated; deadlocked, every peer at its place and a wider detour. A square
        over the goal is left out (that meeting is one in time, not in space: the other
        moves on, and the hold resolves it); one over the start is shrunk to leave it, or
        left out when even its body would not fit."""
        deadlocked = self.deadlocked(now_s)
        extra = self.params.detour_m if deadlocked else 0.0
        margin = self.moving.safety_margin_m
        found = []
        for obstacle in obstacles:
            at_place = deadlocked and peer_name(obstacle.key) is not None
            least = obstacle.radius_m + self.moving.body_radius_m
            for x, y, half in swept_discs(self.as_treated(obstacle), now_s, self.moving,
                                          at_place=at_place, extra_m=extra):
                if max(abs(goal[0] - x), abs(goal[1] - y)) <= half + margin:
                    continue
                half = min(half, max(abs(start[0] - x), abs(start[1] - y)) - margin - SLACK_M)
                if half >= least:
                    found.append(Box(x - half, y - half, 2 * half, 2 * half))
        return tuple(found)

    def step_aside(self, at: Point, speed_mps: float, obstacles: Sequence[MovingObstacle],
                   now_s: float, free: Callable[[Point, Point], bool]) -> Point | None:
        """Where a drone standing at `at` steps to, flying at `speed_mps`, when staying there
        meets the prediction of something that is not a vehicle (as `conflict` judges it;
        vehicles give way by the rules above), or a vehicle is already too close: of the
        places around it that `free(at, place)` lets it fly to, the one whose worst slack
        over the horizon from everything that moves, and from each vehicle standing where
        it is (`least_slack_m`, flown there, then held, over twice the horizon), is the best,
        if that beats staying by `STEP_GAIN_M`; None when staying is clear or no place beats
        it."""
        treated = [self.as_treated(o) for o in obstacles]
        staying = [at] * len(self.moving.offsets_s)
        unseeing = [o for o in treated if peer_name(o.key) is None]
        vehicles = [o for o in treated if peer_name(o.key) is not None]
        if (slack_m(at, now_s, vehicles, self.moving) >= 0.0
                and first_conflict(staying, now_s, unseeing, self.moving) is None):
            return None
        treated += [replace(o, vx_mps=0.0, vy_mps=0.0, intent=()) for o in vehicles]
        # Judged over twice the horizon: a place just ahead of what comes is no way out.
        longer = replace(self.moving, horizon_s=2.0 * self.moving.horizon_s)
        best = None
        best_slack = least_slack_m([at] * len(longer.offsets_s), now_s, treated,
                                   longer) + STEP_GAIN_M
        for distance_m in STEP_ASIDE_M:
            for k in range(STEP_ASIDE_DIRECTIONS):
                angle = 2.0 * math.pi * k / STEP_ASIDE_DIRECTIONS
                place = (at[0] + distance_m * math.cos(angle), at[1] + distance_m * math.sin(angle))
                if not free(at, place):
                    continue
                slack = least_slack_m(flown((at, place), speed_mps, longer), now_s, treated,
                                      longer)
                if slack > best_slack:
                    best, best_slack = place, slack
        return best

    def may_plan(self, now_s: float) -> bool:
        return now_s - self.planned_s >= self.params.replan_every_s

    def may_step(self, now_s: float) -> bool:
        return now_s - self.stepped_s >= self.params.replan_every_s

    def imminent(self, conflict: Conflict | None) -> bool:
        return conflict is not None and conflict.in_s < self.params.imminent_s
