"""Pose estimator: dead reckoning on telemetry velocities, corrected by delayed tile fixes.

Model. The drone reports body-frame velocities (optical flow) and a heading (gyro, which
drifts) at telemetry rate; the bottom camera gives absolute fixes (x, y, yaw) that arrive
late (capture, transfer, detection) and sometimes not at all. Dead reckoning integrates the
velocities rotated into the room frame:

    p_dr(t) = p_dr(t0) + integral R(yaw(t)) v_body(t) dt

and the estimate is p(t) = p_dr(t) + o, with an offset o (position bias, and a heading bias
for yaw) that absorbs drift. A fix z taken at capture time t_c is compared with what the
estimate was *at t_c* (the dead-reckoning history is kept for that), so its age does not
matter; the innovation z - (p_dr(t_c) + o) corrects o with a scalar Kalman gain

    K = P / (P + R),  P <- (1 - K) P,   P grows by q * dt between fixes,

where R comes from the fix's quality. sqrt(P) is the reported position uncertainty (1 sigma),
and the estimate is `fresh` while the last fix is younger than `stale_after_s`. Between
telemetry samples the position is extrapolated with the last velocity, for at most
`max_extrapolation_s`: a velocity that stopped arriving is not flown on for ever.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from groundstation.config import require
from groundstation.types import wrap_angle_rad


@dataclass(frozen=True, slots=True)
class EstimatorParams:
    """Noise model of the estimator (1 sigma figures)."""

    fix_sigma_m: float = 0.01  # a quality-1 tile fix
    fix_yaw_sigma_rad: float = 0.01
    drift_mps: float = 0.05  # velocity bias the offset must absorb: P grows by drift^2 * dt
    yaw_drift_radps: float = 0.01
    history_s: float = 1.0  # how far back a delayed fix may reach
    stale_after_s: float = 0.2  # reliability plan: 3 ticks without a fix
    initial_sigma_m: float = 10.0
    max_extrapolation_s: float = 0.2  # past the last telemetry sample, at most

    def __post_init__(self) -> None:
        for key in ("fix_sigma_m", "fix_yaw_sigma_rad", "drift_mps", "yaw_drift_radps",
                    "history_s", "stale_after_s", "initial_sigma_m", "max_extrapolation_s"):
            require(getattr(self, key) > 0, key, "must be positive")


@dataclass(frozen=True, slots=True)
class Estimate:
    time_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float  # room frame
    vy_mps: float
    sigma_m: float  # 1-sigma position uncertainty
    fix_age_s: float  # since the capture of the newest fix used
    fixes: int
    fresh: bool  # the newest fix is younger than `stale_after_s`


class PoseEstimator:
    """Fuse telemetry velocities and delayed tile fixes. Time is always an argument."""

    def __init__(self, params: EstimatorParams | None = None) -> None:
        self.params = params or EstimatorParams()
        self._times: list[float] = []  # dead-reckoning history, oldest first
        self._dr: list[tuple[float, float, float]] = []  # (x, y, yaw) at each time
        self._v_room = (0.0, 0.0)
        self._offset = [0.0, 0.0, 0.0]  # x, y, yaw
        self._p_pos = self.params.initial_sigma_m**2
        self._p_yaw = math.pi**2
        self._last_fix_s = -math.inf
        self._fixes = 0
        self.rejected = 0  # non-finite or out-of-order inputs, dropped

    def on_telemetry(self, time_s: float, vx_body_mps: float, vy_body_mps: float,
                     yaw_rad: float) -> None:
        """Integrate one telemetry sample (body velocities, the drone's own heading)."""
        values = (time_s, vx_body_mps, vy_body_mps, yaw_rad)
        if not all(math.isfinite(v) for v in values) or (self._times and time_s < self._times[-1]):
            self.rejected += 1
            return
        if not self._times:
            self._append(time_s, (0.0, 0.0, yaw_rad))
            return
        dt_s = time_s - self._times[-1]
        x, y, _ = self._dr[-1]
        heading = yaw_rad + self._offset[2]
        c, s = math.cos(heading), math.sin(heading)
        # Trapezoid on position with the previous room velocity keeps the integration smooth.
        vx_room = c * vx_body_mps - s * vy_body_mps
        vy_room = s * vx_body_mps + c * vy_body_mps
        x += 0.5 * (vx_room + self._v_room[0]) * dt_s
        y += 0.5 * (vy_room + self._v_room[1]) * dt_s
        self._v_room = (vx_room, vy_room)
        self._append(time_s, (x, y, yaw_rad))
        self._p_pos += self.params.drift_mps**2 * dt_s
        self._p_yaw += self.params.yaw_drift_radps**2 * dt_s

    def on_fix(self, capture_time_s: float, x_m: float, y_m: float, yaw_rad: float,
               quality: float = 1.0) -> bool:
        """Correct with a tile fix taken at `capture_time_s`; False if it was dropped."""
        values = (capture_time_s, x_m, y_m, yaw_rad, quality)
        if not all(math.isfinite(v) for v in values) or quality <= 0 or not self._times:
            self.rejected += 1
            return False
        if capture_time_s < self._times[-1] - self.params.history_s:
            self.rejected += 1
            return False
        dr_x, dr_y, dr_yaw = self._dead_reckoning_at(capture_time_s)
        if self._fixes == 0:
            # The first fix defines the offset outright: nothing else is known yet.
            self._offset = [x_m - dr_x, y_m - dr_y, wrap_angle_rad(yaw_rad - dr_yaw)]
            self._p_pos = self.params.fix_sigma_m**2 / quality
            self._p_yaw = self.params.fix_yaw_sigma_rad**2 / quality
        else:
            r_pos = self.params.fix_sigma_m**2 / quality
            k = self._p_pos / (self._p_pos + r_pos)
            self._offset[0] += k * (x_m - (dr_x + self._offset[0]))
            self._offset[1] += k * (y_m - (dr_y + self._offset[1]))
            self._p_pos *= 1.0 - k
            r_yaw = self.params.fix_yaw_sigma_rad**2 / quality
            k_yaw = self._p_yaw / (self._p_yaw + r_yaw)
            innovation = wrap_angle_rad(yaw_rad - (dr_yaw + self._offset[2]))
            self._offset[2] = wrap_angle_rad(self._offset[2] + k_yaw * innovation)
            self._p_yaw *= 1.0 - k_yaw
        self._last_fix_s = max(self._last_fix_s, capture_time_s)
        self._fixes += 1
        return True

    def estimate(self, time_s: float) -> Estimate | None:
        """The estimate at `time_s` (extrapolated from the last telemetry), None before any."""
        if not self._times or self._fixes == 0:
            return None
        x, y, yaw = self._dr[-1]
        ahead_s = max(0.0, time_s - self._times[-1])
        moved_s = min(ahead_s, self.params.max_extrapolation_s)
        return Estimate(
            time_s=time_s,
            x_m=x + self._offset[0] + self._v_room[0] * moved_s,
            y_m=y + self._offset[1] + self._v_room[1] * moved_s,
            yaw_rad=wrap_angle_rad(yaw + self._offset[2]),
            vx_mps=self._v_room[0],
            vy_mps=self._v_room[1],
            sigma_m=math.sqrt(self._p_pos + self.params.drift_mps**2 * ahead_s),
            fix_age_s=time_s - self._last_fix_s,
            fixes=self._fixes,
            fresh=time_s - self._last_fix_s <= self.params.stale_after_s,
        )

    def pose_at(self, time_s: float) -> tuple[float, float, float] | None:
        """(x_m, y_m, yaw_rad) at `time_s`: from the dead-reckoning history for a past time
        (the oldest kept sample before it), extrapolated for a later one; None before a fix.
        A range sweep or a frame is placed with the pose of when it was taken."""
        if not self._times or self._fixes == 0 or not math.isfinite(time_s):
            return None
        if time_s >= self._times[-1]:
            est = self.estimate(time_s)
            assert est is not None
            return est.x_m, est.y_m, est.yaw_rad
        x, y, yaw = self._dead_reckoning_at(time_s)
        return x + self._offset[0], y + self._offset[1], wrap_angle_rad(yaw + self._offset[2])

    def turn_rate_at(self, time_s: float, span_s: float = 0.1) -> float:
        """How fast the heading turned (rad/s, counter-clockwise) over the `span_s` of the
        kept history up to `time_s`; 0 without two samples there."""
        if not self._times or not math.isfinite(time_s):
            return 0.0
        end_s = min(time_s, self._times[-1])
        start_s = max(end_s - span_s, self._times[0])
        if end_s <= start_s:
            return 0.0
        turned = self._dead_reckoning_at(end_s)[2] - self._dead_reckoning_at(start_s)[2]
        return wrap_angle_rad(turned) / (end_s - start_s)

    def _append(self, time_s: float, sample: tuple[float, float, float]) -> None:
        self._times.append(time_s)
        self._dr.append(sample)
        cut = bisect.bisect_left(self._times, time_s - self.params.history_s)
        if cut > 0:
            del self._times[:cut]
            del self._dr[:cut]

    def _dead_reckoning_at(self, time_s: float) -> tuple[float, float, float]:
        """Dead reckoning linearly interpolated at `time_s` within the kept history."""
        i = bisect.bisect_left(self._times, time_s)
        if i == 0:
            return self._dr[0]
        if i >= len(self._times):
            return self._dr[-1]
        t0, t1 = self._times[i - 1], self._times[i]
        w = (time_s - t0) / (t1 - t0) if t1 > t0 else 1.0
        (x0, y0, a0), (x1, y1, a1) = self._dr[i - 1], self._dr[i]
        return x0 + w * (x1 - x0), y0 + w * (y1 - y0), a0 + w * wrap_angle_rad(a1 - a0)
