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
"""

from __future__ import annotations

import math

import numpy as np

from groundstation.control.polyline import Polyline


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
    ) -> None:
        self.cruise_speed_mps = cruise_speed_mps
        self.acceleration_mps2 = acceleration_mps2
        arcs = [float(a) for a in path.arc_m[1:-1]]
        speeds = []
        for i in range(1, len(path.vertices) - 1):
            half_sine = math.sin(bend_angle_rad(path, i, bend_window_m) / 2.0)
            cap = bend_speed_change_mps / (2.0 * half_sine) if half_sine > 0 else math.inf
            speeds.append(min(cap, cruise_speed_mps))
        self._arc_m = np.array([*arcs, path.length_m])
        self._speed_sq = np.square(np.array([*speeds, 0.0]))

    def limit_at(self, arc_m: float) -> float:
        """v_max at arc length `arc_m` [m/s]."""
        ahead = self._arc_m >= arc_m
        if not ahead.any():
            return 0.0
        room = self._speed_sq[ahead] + 2.0 * self.acceleration_mps2 * (self._arc_m[ahead] - arc_m)
        return min(self.cruise_speed_mps, math.sqrt(float(room.min())))
