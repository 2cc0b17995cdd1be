"""The reference point: where on the path the drone should be now, and how fast it moves.

The point sits at arc length s_r of the path. Each tick its speed v_r rises by at most
a dt and never exceeds the `SpeedProfile` limit at s_r (cruise speed, slowed before bends
and the goal); then it moves on by lambda v_r dt, with lambda the weight of eq. (7) for the
drone's current path error, so it waits while the drone is away from the path (lambda = 0
beyond L0). It never moves back, never passes the goal, and never gets more than
`max_lead_m` ahead of the drone's own projection onto the path, so a drone held back (wind,
a wall) is not left chasing a point that ran away.

What the loops need from it: its position, the path's unit tangent there, and the speed and
acceleration it actually moved with (the feed-forward of `follower.py`; the acceleration is
clipped to the design value +-a).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.control.polyline import Polyline
from groundstation.control.speed_profile import SpeedProfile


@dataclass(frozen=True, slots=True)
class ReferenceState:
    arc_m: float
    xy_m: np.ndarray
    tangent: np.ndarray
    speed_mps: float
    acceleration_mps2: float


class ReferencePoint:
    """The moving reference on `path`; `advance` once per tick."""

    def __init__(
        self, path: Polyline, profile: SpeedProfile, acceleration_mps2: float, max_lead_m: float
    ) -> None:
        self._path = path
        self._profile = profile
        self._acceleration_mps2 = acceleration_mps2
        self._max_lead_m = max_lead_m
        self._arc_m = 0.0
        self._speed_mps = 0.0
        self._moved_mps = 0.0

    @property
    def arc_m(self) -> float:
        return self._arc_m

    @property
    def at_goal(self) -> bool:
        return self._arc_m >= self._path.length_m

    def start(self, arc_m: float, speed_mps: float) -> None:
        """Place the point at `arc_m`, already moving at `speed_mps` (clamped to the profile)."""
        self._arc_m = min(max(arc_m, 0.0), self._path.length_m)
        limit = self._profile.limit_at(self._arc_m)
        self._speed_mps = min(max(speed_mps, 0.0), limit)
        self._moved_mps = self._speed_mps

    def advance(self, drone_arc_m: float, weight: float, dt_s: float) -> ReferenceState:
        """Move on by one tick of `dt_s` for a drone projected at `drone_arc_m`."""
        self._speed_mps = min(
            self._speed_mps + self._acceleration_mps2 * dt_s, self._profile.limit_at(self._arc_m)
        )
        reach = min(drone_arc_m + self._max_lead_m, self._path.length_m)
        before = self._arc_m
        self._arc_m = max(before, min(before + weight * self._speed_mps * dt_s, reach))
        moved_mps = (self._arc_m - before) / dt_s
        # Clipped to the design value: a reference held back by the lead or by lambda must
        # not turn into a kick of the acceleration feed-forward.
        limit = self._acceleration_mps2
        acceleration = min(max((moved_mps - self._moved_mps) / dt_s, -limit), limit)
        self._moved_mps = moved_mps
        return ReferenceState(
            arc_m=self._arc_m,
            xy_m=self._path.point_at(self._arc_m),
            tangent=self._path.direction_at(self._arc_m),
            speed_mps=moved_mps,
            acceleration_mps2=acceleration,
        )
