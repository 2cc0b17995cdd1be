"""The reference speed along a path: the cruise speed, lowered for bends and for the goal.

At a bend of angle theta the reference velocity turns by theta: at speed v that is a step of
|dv| = 2 v sin(theta / 2) in the velocity the loops must follow, and the transient path error
it leaves (the overshoot at the bend) grows with |dv|. So the speed at a bend is capped at

    v_bend = dv_max / (2 sin(theta / 2))

theta is measured between the chords that reach `window` metres either side of the vertex,
so a turn spread over many closely spaced waypoints (an MPFM path) counts like one sharp
corner of the same total angle. Ahead of every bend, and of the goal (v = 0), the speed falls
at the deceleration a, giving the limit at arc length s

    v_max(s) = min(v_cruise, min over vertices i ahead of s of sqrt(v_i^2 + 2 a (s_i - s))).

Accelerating out of a bend is not part of the limit: the reference point keeps its own speed
and gains at most a dt per tick (see `follower.py`).

Room to stop by itself: if the ground station dies, the vehicle flies its last command until
its own link timeout T_link, then (eq. (1), first order) reacts after the dead time theta and
its velocity decays with the time constant tau. It covers v (T_link + theta + tau), which must
fit inside the clearance c(s) to the nearest obstacle or wall grown by the body radius:

    v_stop(s) = c(s) / (T_link + theta + tau)

c is sampled along the path (`Clearance`, from the flight core's map); between samples its
1-Lipschitz bound is used, and each sample is a point the speed falls towards at a, like a bend.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from groundstation.control.plant import AxisPlant
from groundstation.control.polyline import Polyline


@dataclass(frozen=True, slots=True)
class Clearance:
    """c(s): at each arc length along a path, the distance from the path to the nearest
    obstacle or wall grown by the body radius [m] (negative inside)."""

    arc_m: tuple[float, ...]  # increasing, from 0 to the path length
    clearance_m: tuple[float, ...]


def stopping_time_s(link_timeout_s: float, plant: AxisPlant) -> float:
    """T_link + theta + tau: the distance the vehicle covers alone, per m/s of speed."""
    return link_timeout_s + plant.delay_s + plant.time_constant_s


def sample_arcs_m(path: Polyline, spacing_m: float) -> np.ndarray:
    """Arc lengths every `spacing_m` along `path`, its vertices and its end included."""
    steps = np.arange(0.0, path.length_m, spacing_m)
    arcs: np.ndarray = np.unique(np.concatenate([steps, path.arc_m]))
    return arcs


def bend_angle_rad(path: Polyline, vertex: int, window_m: float) -> float:
    """The angle the path turns through at an interior vertex, over chords of `window_m`."""
    arc = float(path.arc_m[vertex])
    here = path.vertices[vertex]
    incoming = here - path.point_at(arc - window_m)
    outgoing = path.point_at(arc + window_m) - here
    norms = float(np.hypot(*incoming) * np.hypot(*outgoing))
    if norms == 0.0:
        return 0.0
    cosine = float(incoming @ outgoing) / norms
    return math.acos(min(max(cosine, -1.0), 1.0))


class SpeedProfile:
    """v_max(s) along `path` for a cruise speed, a deceleration and a bend velocity step."""

    def __init__(
        self,
        path: Polyline,
        cruise_speed_mps: float,
        acceleration_mps2: float,
        bend_speed_change_mps: float,
        bend_window_m: float,
        *,
        clearance: Clearance | None = None,
        stopping_time_s: float = 1.0,
    ) -> None:
        self.cruise_speed_mps = cruise_speed_mps
        self.acceleration_mps2 = acceleration_mps2
        self.stopping_time_s = stopping_time_s
        arcs = [float(a) for a in path.arc_m[1:-1]]
        speeds = []
        for i in range(1, len(path.vertices) - 1):
            half_sine = math.sin(bend_angle_rad(path, i, bend_window_m) / 2.0)
            cap = bend_speed_change_mps / (2.0 * half_sine) if half_sine > 0 else math.inf
            speeds.append(min(cap, cruise_speed_mps))
        self._clear_arc_m = np.array(clearance.arc_m if clearance else (), dtype=float)
        self._clear_m = np.array(clearance.clearance_m if clearance else (), dtype=float)
        stops = list(np.maximum(self._clear_m, 0.0) / stopping_time_s)
        arc_m = np.array([*arcs, *self._clear_arc_m, path.length_m])
        speed_sq = np.square(np.array([*speeds, *stops, 0.0]))
        # In order of arc length, so the points ahead of `limit_at`'s are one slice.
        order = np.argsort(arc_m, kind="stable")
        self._arc_m, self._speed_sq = arc_m[order], speed_sq[order]
        self._arcs: list[float] = self._arc_m.tolist()

    def limit_at(self, arc_m: float) -> float:
        """v_max at arc length `arc_m` [m/s]."""
        first = bisect.bisect_left(self._arcs, arc_m)  # the first point with arc >= arc_m
        if first == len(self._arcs) or math.isnan(arc_m):
            return 0.0
        room = self._speed_sq[first:] + 2.0 * self.acceleration_mps2 * (
            self._arc_m[first:] - arc_m)
        return min(self.cruise_speed_mps, math.sqrt(float(room.min())),
                   self.stop_limit_at(arc_m))

    def stop_limit_at(self, arc_m: float) -> float:
        """v_stop at `arc_m`: the clearance there (its 1-Lipschitz bound from the nearest
        samples) over the stopping time; infinite without a clearance."""
        if len(self._clear_m) == 0:
            return math.inf
        bound = np.max(self._clear_m - np.abs(self._clear_arc_m - arc_m))
        return max(float(bound), 0.0) / self.stopping_time_s
