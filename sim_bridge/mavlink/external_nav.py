"""The vehicle's own position estimate: external-vision fixes fused with its flow and IMU.

What ArduPilot's EKF3 (external navigation source) and PX4's EKF2 (vision fusion) give a
vehicle flying indoors on VISION_POSITION_ESTIMATE, in the smallest form with the same
behaviour on the wire: local NED (north = room x, east = -room y, down = -room z,
docs/frames.md), valid only while fixes keep coming.

- Between fixes the position is propagated with the vehicle's own sensors: the optical-flow
  body velocity (forward, right) rotated by the measured heading; the height is the
  downward range finder's (the flow sensor's ground distance), its rate the IMU's.
- A fix is fused at its capture time (`usec` on the vehicle clock, as the ground station
  stamps it; a stamp from the future or older than `HISTORY_S` counts as now): the
  innovation against the estimate of that instant moves the estimate by `FIX_GAIN`, the
  delay compensation the real filters do with their fusion time horizon. The first fix after
  the estimate went stale resets it.
- `valid` while the last fix is younger than `STALE_AFTER_S`; position modes and arming in
  GUIDED / OFFBOARD need it (ArduPilot also needs the EKF origin, SET_GPS_GLOBAL_ORIGIN).
"""

from __future__ import annotations

import bisect
import math
from collections import deque

from groundstation.types import wrap_angle_rad

STALE_AFTER_S = 1.0  # no fix for this long: no position estimate
FIX_GAIN = 0.3  # share of a fix's innovation taken at once (the rest is the flow's)
HISTORY_S = 1.0  # how far back a fix's capture time can reach


class VehicleEstimate:
    """North, east, down, their rates and the heading, as the autopilot believes them."""

    def __init__(self) -> None:
        self.position_ned_m = (0.0, 0.0, 0.0)
        self.velocity_ned_mps = (0.0, 0.0, 0.0)
        self.yaw_ned_rad = 0.0
        self.origin: tuple[int, int, int] | None = None  # lat e7, lon e7, alt mm
        self.fixes = 0
        self._t_s = 0.0
        self._last_fix_s = -math.inf
        self._times: deque[float] = deque()
        self._history: deque[tuple[float, float]] = deque()  # (north, east) at `_times`

    @property
    def valid(self) -> bool:
        return self.age_s <= STALE_AFTER_S

    @property
    def age_s(self) -> float:
        """Time since the last fused fix (inf: none yet)."""
        return max(0.0, self._t_s - self._last_fix_s)

    def propagate(self, t_s: float, v_forward_mps: float, v_right_mps: float,
                  yaw_ned_rad: float, height_m: float, climb_mps: float) -> None:
        """Dead-reckon from the last update to `t_s` with the body velocity and heading."""
        dt = t_s - self._t_s
        c, s = math.cos(yaw_ned_rad), math.sin(yaw_ned_rad)
        vn, ve = c * v_forward_mps - s * v_right_mps, s * v_forward_mps + c * v_right_mps
        north, east, _ = self.position_ned_m
        if dt > 0:
            north, east = north + vn * dt, east + ve * dt
        self.position_ned_m = (north, east, -height_m)
        self.velocity_ned_mps = (vn, ve, -climb_mps)
        self.yaw_ned_rad = wrap_angle_rad(yaw_ned_rad)
        self._t_s = t_s
        self._times.append(t_s)
        self._history.append((north, east))
        while self._times and self._times[0] < t_s - HISTORY_S:
            self._times.popleft()
            self._history.popleft()

    def fuse(self, t_s: float, capture_s: float, north_m: float, east_m: float) -> None:
        """A vision fix of the horizontal position, taken at `capture_s` (vehicle clock)."""
        north, east, down = self.position_ned_m
        if not self.valid:
            self.position_ned_m = (north_m, east_m, down)
            self._shift_history(north_m - north, east_m - east)
        else:
            then_n, then_e = self._at(capture_s)
            dn, de = FIX_GAIN * (north_m - then_n), FIX_GAIN * (east_m - then_e)
            self.position_ned_m = (north + dn, east + de, down)
            self._shift_history(dn, de)
        self.fixes += 1
        self._last_fix_s = t_s

    def _at(self, t_s: float) -> tuple[float, float]:
        """The estimate at time `t_s`: remembered, or extrapolated from the latest one."""
        if self._times and self._times[0] <= t_s <= self._times[-1]:
            return self._history[bisect.bisect_left(self._times, t_s)]
        ahead_s = max(0.0, t_s - self._t_s)
        north, east, _ = self.position_ned_m
        vn, ve, _ = self.velocity_ned_mps
        return north + vn * ahead_s, east + ve * ahead_s

    def _shift_history(self, dn: float, de: float) -> None:
        """A correction moves the whole remembered track (later fixes compare against it)."""
        self._history = deque((n + dn, e + de) for n, e in self._history)
