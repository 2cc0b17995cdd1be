"""Moving obstacles in the planner: predicted discs, the space-time conflict with our path,
and the discs a re-plan avoids.

A moving obstacle (another vehicle, a tracked range object) is a disc seen at a place and a
time, moving at a velocity (`MovingLike`). Its prediction at a later time t is a straight line
at that velocity, or, when it published its designed path (`intent`), that path walked at its
speed. The prediction's 1-sigma grows with its age (`sigma_growth_mps`), so a peer heard long
ago (or no longer heard) is a disc at its last known place that keeps growing: never dropped.

Our remaining path, flown at the cruise speed from where the drone is, meets a prediction when
at some time t over the horizon the two centres are closer than the obstacle's radius + our
body radius + the safety margin + k sigma(t) (`first_conflict`). A re-plan avoids the discs
the prediction sweeps over the horizon (`swept_discs`, drawn as square obstacles for
`plan_path`, which adds the safety margin itself): MPFM stays the local method, the moving
obstacles enter it as the obstacles of that plan (the paper's eq. 5-6 unchanged).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from typing import Protocol

from groundstation.config import require
from groundstation.planning.geometry import Point


class MovingLike(Protocol):
    """What a prediction reads of a moving obstacle (`flight.moving.MovingObstacle`)."""

    @property
    def key(self) -> str: ...
    @property
    def x_m(self) -> float: ...
    @property
    def y_m(self) -> float: ...
    @property
    def vx_mps(self) -> float: ...
    @property
    def vy_mps(self) -> float: ...
    @property
    def radius_m(self) -> float: ...
    @property
    def sigma_m(self) -> float: ...
    @property
    def seen_s(self) -> float: ...
    @property
    def intent(self) -> tuple[Point, ...]: ...


@dataclass(frozen=True, slots=True)
class MovingParams:
    """How predictions are made and compared with our path (the `[runtime.traffic]` table
    gives the first five, `flight.traffic.TrafficParams.moving`)."""

    horizon_s: float  # predictions are compared with our path this far ahead
    step_s: float  # ... sampled this often
    k_sigma: float  # the disc grows by k sigma(t)
    sigma_growth_mps: float  # a prediction's 1-sigma grows this fast with its age
    max_sigma_m: float  # ... up to this (a peer silent for ever still lets us pass)
    body_radius_m: float  # ours
    safety_margin_m: float  # the planner's

    def __post_init__(self) -> None:
        require(self.horizon_s > 0, "horizon_s", "must be positive")
        require(self.step_s > 0, "step_s", "must be positive")
        require(self.k_sigma >= 0, "k_sigma", "must not be negative")
        require(self.sigma_growth_mps >= 0, "sigma_growth_mps", "must not be negative")

    @property
    def offsets_s(self) -> tuple[float, ...]:
        """The sample times over the horizon, from now (0) on."""
        n = math.ceil(self.horizon_s / self.step_s - 1e-9)
        return tuple(min(k * self.step_s, self.horizon_s) for k in range(n + 1))


@dataclass(frozen=True, slots=True)
class Conflict:
    """Our path meets a prediction: which, how soon, and how close the centres come."""

    key: str
    in_s: float  # from now
    distance_m: float  # centre to centre then
    needed_m: float  # what it should have been at least


def predict(obstacle: MovingLike, t_s: float) -> Point:
    """The obstacle's centre at time `t_s` (the flight core's clock)."""
    age = max(0.0, t_s - obstacle.seen_s)
    here = (obstacle.x_m, obstacle.y_m)
    if not obstacle.intent:
        return (here[0] + obstacle.vx_mps * age, here[1] + obstacle.vy_mps * age)
    return walk((here, *obstacle.intent), math.hypot(obstacle.vx_mps, obstacle.vy_mps) * age)


def walk(points: Sequence[Point], distance_m: float) -> Point:
    """The point `distance_m` along a polyline (its end beyond it)."""
    left = max(0.0, distance_m)
    for a, b in pairwise(points):
        length = math.dist(a, b)
        if left <= length and length > 0.0:
            f = left / length
            return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
        left -= length
    return points[-1]


def sigma_at(obstacle: MovingLike, t_s: float, params: MovingParams) -> float:
    """The prediction's 1-sigma at `t_s`: its own, grown with the prediction's age."""
    grown = obstacle.sigma_m + params.sigma_growth_mps * max(0.0, t_s - obstacle.seen_s)
    return min(grown, max(obstacle.sigma_m, params.max_sigma_m))


def disc_reach_m(obstacle: MovingLike, t_s: float, params: MovingParams, *,
                 extra_m: float = 0.0) -> float:
    """Half the side of the square a re-plan avoids at `t_s` (the planner adds its margin):
    its radius, our body's and k sigma(t), plus `extra_m` (a wider detour)."""
    return (obstacle.radius_m + params.body_radius_m + extra_m
            + params.k_sigma * sigma_at(obstacle, t_s, params))


DEEPER_M = 0.05  # already too close: only coming closer than this again is a conflict


def first_conflict(ours: Sequence[Point], now_s: float, obstacles: Sequence[MovingLike],
                   params: MovingParams) -> Conflict | None:
    """The soonest time over the horizon at which our path, `ours` (our centre at each of
    `params.offsets_s` from `now_s`), comes closer to a prediction than its disc, our body
    and the safety margin allow; None when it never does. Already that close now (a disc
    that grew over us, a peer that came to us), only coming closer still is a conflict:
    the way out is never one."""
    found: Conflict | None = None
    for obstacle in obstacles:
        inside_m: float | None = None  # the distance now, when already too close
        for offset, (x, y) in zip(params.offsets_s, ours, strict=True):
            if found is not None and offset >= found.in_s:
                break
            t = now_s + offset
            px, py = predict(obstacle, t)
            needed = disc_reach_m(obstacle, t, params) + params.safety_margin_m
            distance = math.hypot(px - x, py - y)
            if offset == 0.0 and distance < needed:
                inside_m = distance
            if distance < needed and (inside_m is None or distance < inside_m - DEEPER_M):
                found = Conflict(obstacle.key, offset, distance, needed)
                break
    return found


def slack_m(at: Point, t_s: float, obstacles: Sequence[MovingLike], params: MovingParams
            ) -> float:
    """How much farther than `first_conflict` needs our centre at `at` is from the
    predictions at `t_s`, at worst: negative where it is too close; infinite with nothing
    to stay away from."""
    least = math.inf
    for obstacle in obstacles:
        px, py = predict(obstacle, t_s)
        needed = disc_reach_m(obstacle, t_s, params) + params.safety_margin_m
        least = min(least, math.hypot(px - at[0], py - at[1]) - needed)
    return least


def least_slack_m(ours: Sequence[Point], now_s: float, obstacles: Sequence[MovingLike],
                  params: MovingParams) -> float:
    """`slack_m` at worst over the horizon, our centre at `ours` at each of
    `params.offsets_s` from `now_s`."""
    return min((slack_m(at, now_s + offset, obstacles, params)
                for offset, at in zip(params.offsets_s, ours, strict=True)), default=math.inf)


def flown(waypoints: Sequence[Point], speed_mps: float, params: MovingParams) -> list[Point]:
    """Our centre at each of `params.offsets_s` along `waypoints` (from where we are) at
    `speed_mps`: where we will be if we fly on."""
    return [walk(waypoints, speed_mps * offset) for offset in params.offsets_s]


def swept_discs(obstacle: MovingLike, now_s: float, params: MovingParams, *,
                at_place: bool = False, extra_m: float = 0.0,
                ) -> tuple[tuple[float, float, float], ...]:
    """(x_m, y_m, half side_m) of the squares a re-plan avoids: the prediction over the
    horizon; or one where it is now, as uncertain as it will be at the horizon's end, for
    an obstacle standing still or counted only at its place (`at_place`: a vehicle that
    yields to us)."""
    if at_place or (obstacle.vx_mps == obstacle.vy_mps == 0.0 and not obstacle.intent):
        x, y = predict(obstacle, now_s)
        end_s = now_s + params.horizon_s
        return ((x, y, disc_reach_m(obstacle, end_s, params, extra_m=extra_m)),)
    discs = []
    for offset in params.offsets_s:
        x, y = predict(obstacle, now_s + offset)
        discs.append((x, y, disc_reach_m(obstacle, now_s + offset, params, extra_m=extra_m)))
    return tuple(discs)


Track = tuple[tuple[float, float, float, float], ...]
"""(ahead_s, x_m, y_m, radius_m) over the horizon: a prediction as the bus shows it."""


def predicted_track(obstacle: MovingLike, now_s: float, params: MovingParams) -> Track:
    """(ahead_s, x_m, y_m, radius_m) over the horizon from `now_s`: where it will be, its own
    radius grown by k sigma(t) (not by our body or margin), as the bus's `moving` key shows it."""
    return tuple((offset, *predict(obstacle, now_s + offset),
                  obstacle.radius_m + params.k_sigma * sigma_at(obstacle, now_s + offset, params))
                 for offset in params.offsets_s)


def has_way(own: str, other: str) -> bool:
    """The right-of-way between two vehicles, a total order on their names: the lower name
    has it (flies on and avoids the other only where it is now); the other yields (avoids
    the prioritised one's whole predicted corridor, and holds when it cannot)."""
    return own < other
