"""Intermediate goals along a route: a carrot `lookahead_m` ahead of the agent (pure pursuit).

The global layer's route is a polyline from the start to the goal. The agent's progress is
the arc length of its closest point on the route, searched only ahead of the progress so far
(so a route that doubles back around a thin wall cannot make it jump), and the intermediate
goal handed to the field is the route point `lookahead_m` further on, or the goal itself
near the end. Because MPFM's repulsion is scaled by d(q, q_goal)^beta (eq. 5), a near carrot
also keeps the repulsion moderate in narrow passages. With an infinite lookahead the carrot
is always the goal: that is how the field methods without the global layer use it.
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

from groundstation.planning.geometry import Array


class RouteTracker:
    """Follows progress along `route` (V >= 2, start first, goal last)."""

    def __init__(self, route: Array, lookahead_m: float) -> None:
        self.route = np.asarray(route, dtype=float)
        self.lookahead_m = lookahead_m
        legs = np.diff(self.route, axis=0)
        leg_length = np.hypot(legs[:, 0], legs[:, 1])
        # Plain floats: a step looks at a few legs, where array calls cost more than the sums.
        self._leg_length: list[float] = leg_length.tolist()
        self._leg_start: list[float] = np.concatenate(
            [[0.0], np.cumsum(leg_length)[:-1]]).tolist()
        self.length_m = float(leg_length.sum())
        self.progress_m = 0.0
        self._vertices: list[tuple[float, float]] = [(x, y) for x, y in self.route.tolist()]

    def point_at(self, arc_m: float) -> Array:
        """The route point at arc length `arc_m` (clamped to the route)."""
        if arc_m >= self.length_m:
            goal: Array = self.route[-1]
            return goal
        leg = bisect_right(self._leg_start, arc_m) - 1
        share = (arc_m - self._leg_start[leg]) / max(self._leg_length[leg], 1e-12)
        (ax, ay), (bx, by) = self._vertices[leg], self._vertices[leg + 1]
        return np.array([ax + share * (bx - ax), ay + share * (by - ay)])

    def update(self, q: Array) -> tuple[Array, float]:
        """Advance the progress to agent position `q`; return the intermediate goal and the
        remaining distance (to the intermediate goal, then along the route)."""
        if self.lookahead_m == math.inf:
            goal = self.route[-1]
            return goal, math.hypot(q[0] - goal[0], q[1] - goal[1])
        qx, qy = float(q[0]), float(q[1])
        best_gap, best_arc = math.inf, self.progress_m
        # Only the legs from the current progress to one lookahead beyond it: a few at most.
        leg = bisect_right(self._leg_start, self.progress_m) - 1
        while leg < len(self._leg_length) and (
            self._leg_start[leg] <= self.progress_m + self.lookahead_m
        ):
            (ax, ay), (bx, by) = self._vertices[leg], self._vertices[leg + 1]
            dx, dy = bx - ax, by - ay
            length_sq = dx * dx + dy * dy
            t = 0.0 if length_sq == 0.0 else min(max(((qx - ax) * dx + (qy - ay) * dy)
                                                     / length_sq, 0.0), 1.0)
            gap = math.hypot(qx - ax - t * dx, qy - ay - t * dy)
            if gap < best_gap:
                best_gap = gap
                best_arc = self._leg_start[leg] + t * self._leg_length[leg]
            leg += 1
        self.progress_m = max(self.progress_m, best_arc)
        carrot_m = min(self.progress_m + self.lookahead_m, self.length_m)
        carrot = self.point_at(carrot_m)
        remaining = math.hypot(qx - carrot[0], qy - carrot[1]) + self.length_m - carrot_m
        return carrot, remaining
