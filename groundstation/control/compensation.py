"""Path compensation, eq. (7) and Fig. 12 of the paper.

With the drone at p between the "previous" and the "next" waypoint:

    Target_WP       = next - p                          towards the next waypoint
    Target_pathline = foot - p                          perpendicular back onto the path line
    L               = |foot - p|                        the path error
    lambda          = 1 - (L / L0)^n  if L < L0,  0 otherwise          (n = 4, L0 = 0.5 m)
    Tar             = lambda Target_WP + (1 - lambda) Target_pathline

where foot is the foot of the perpendicular from p onto the segment previous -> next
(clamped to the segment, so a drone beyond either end is sent back to that end). Near the
path (L << L0) lambda stays close to 1 and Tar barely changes; far from it Tar turns
straight back towards the path. The two cases meet at L = L0, where lambda = 0 either way.

Tar is the position error the PD loops regulate: the position reference is p + Tar =
lambda next + (1 - lambda) foot, a point between the next waypoint and the path line.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.config import require

Xy = Sequence[float] | np.ndarray  # a point or a vector (x, y)


@dataclass(frozen=True, slots=True)
class CompensationParams:
    """L0 and n of eq. (7)."""

    threshold_m: float = 0.5
    exponent: float = 4.0

    def __post_init__(self) -> None:
        require(self.threshold_m > 0, "threshold_m", "must be positive")
        require(self.exponent > 0, "exponent", "must be positive")


@dataclass(frozen=True, slots=True)
class Compensation:
    """Every quantity of eq. (7) for one position, in the room frame (metres)."""

    foot_xy_m: tuple[float, float]
    path_error_m: float
    weight: float
    target_wp_xy_m: tuple[float, float]
    target_pathline_xy_m: tuple[float, float]
    target_xy_m: tuple[float, float]


def blend_weight(path_error_m: float, params: CompensationParams) -> float:
    """lambda of eq. (7): 1 - (L / L0)^n for L < L0, else 0."""
    if path_error_m >= params.threshold_m:
        return 0.0
    return 1.0 - math.pow(path_error_m / params.threshold_m, params.exponent)


def foot_on_segment(
    px: float, py: float, start_xy: tuple[float, float], end_xy: tuple[float, float]
) -> tuple[float, float, float]:
    """The nearest point (x, y) of segment start -> end to (px, py), and its fraction along it."""
    (ax, ay), (bx, by) = start_xy, end_xy
    cx, cy = bx - ax, by - ay
    length_sq = cx * cx + cy * cy
    if length_sq == 0.0:
        return ax, ay, 0.0
    fraction = min(max(((px - ax) * cx + (py - ay) * cy) / length_sq, 0.0), 1.0)
    return ax + fraction * cx, ay + fraction * cy, fraction


def compensate(
    position_xy_m: tuple[float, float],
    previous_xy_m: tuple[float, float],
    next_xy_m: tuple[float, float],
    params: CompensationParams,
) -> Compensation:
    """Eq. (7) for the drone at `position_xy_m` between two waypoints."""
    p, nxt = _pair(position_xy_m), _pair(next_xy_m)
    fx, fy, _ = foot_on_segment(*p, _pair(previous_xy_m), nxt)
    return compensate_towards(p, (fx, fy), nxt, params)


def compensate_towards(
    position_xy: Xy, foot_xy: Xy, target_xy: Xy, params: CompensationParams
) -> Compensation:
    """Eq. (7) from a path foot already found; `target_xy` is where Target_WP points."""
    (px, py), (fx, fy), (tx, ty) = _pair(position_xy), _pair(foot_xy), _pair(target_xy)
    to_target = (tx - px, ty - py)
    to_path = (fx - px, fy - py)
    error = math.hypot(*to_path)
    weight = blend_weight(error, params)
    rest = 1.0 - weight
    return Compensation(
        foot_xy_m=(fx, fy),
        path_error_m=error,
        weight=weight,
        target_wp_xy_m=to_target,
        target_pathline_xy_m=to_path,
        target_xy_m=(weight * to_target[0] + rest * to_path[0],
                     weight * to_target[1] + rest * to_path[1]),
    )


def _pair(v: Xy) -> tuple[float, float]:
    return float(v[0]), float(v[1])
