"""The safety rules of the reliability plan, as a pure supervisor evaluated every tick.

| condition                     | after            | action                                  |
| ----------------------------- | ---------------- | --------------------------------------- |
| no tile fix                   | 0.2 s (3 ticks)  | HOLD: zero horizontal command, keep alt |
|                               | 1 s              | HOVER: all-zero command                 |
|                               | 5 s              | LAND (latched)                          |
| after a loss of 1 s or more   |                  | resume only after 5 good fixes in a row |
| stale telemetry               | 3 periods        | STALE: no new motion commands (HOLD)    |
|                               | 1 s / 5 s        | HOVER / LAND (latched)                  |
| no progress along the path    | < 5 cm in 2 s    | HOVER (the mission reports NO_PATH)     |
| pose outside the geofence     | at once / 0.5 s  | HOVER / LAND (latched)                  |
| the plant parts from eq. (1)  | 1.5 s window     | HOVER, then LAND (`model_mismatch`)     |

The last rule is the core's (`flight.health.HealthMonitor`, fed the commands it sends): its
thresholds are here with the others.

Actions are ordered NONE < HOLD < HOVER < LAND; the strongest one that applies wins, and a
LAND, once decided, stays. Time is an argument: the supervisor reads no clock.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

from groundstation.config import require

LOSS_REASONS = frozenset({"localization_lost", "telemetry_lost", "geofence_breach"})
"""The reasons that take the pose or the link away (a HOVER or a LAND): once they are over,
the mission decides afresh from where the drone is (`FlightCore`), never from before."""


class Action(enum.IntEnum):
    NONE = 0
    HOLD = 1
    HOVER = 2
    LAND = 3


@dataclass(frozen=True, slots=True)
class SafetyParams:
    """The thresholds of the reliability plan's rules (configs/default.toml explains each)."""

    fix_hold_after_s: float = 0.2  # no tile fix: HOLD
    fix_hover_after_s: float = 1.0  # ... HOVER
    fix_land_after_s: float = 5.0  # ... LAND
    fixes_to_resume: int = 5  # good fixes in a row after a long loss
    telemetry_rate_hz: float = 30.0  # the rate the link delivers telemetry at
    telemetry_stale_periods: int = 3  # STALE (HOLD) after this many periods
    telemetry_hover_after_s: float = 1.0
    telemetry_land_after_s: float = 5.0
    progress_window_s: float = 2.0  # progress along the path is judged over this
    progress_min_m: float = 0.05  # ... and must be at least this
    geofence_margin_m: float = 0.1  # the fence: the room shrunk by this
    breach_land_after_s: float = 0.5  # outside the fence: HOVER, LAND after this
    model_check: bool = True  # watch the velocity against eq. (1) (flight/health.py)
    model_horizon_s: float = 0.4  # each velocity sample predicted from the one this long before
    model_window_s: float = 1.5  # the prediction errors are judged over this
    model_error_mps: float = 0.25  # mismatch: the unexplained RMS above this (noise, a lossy
    # link's misses; docs/control.md §11) ...
    model_error_ratio: float = 0.5  # ... and above this times the RMS change predicted
    model_persist_s: float = 0.5  # ... in every window for this long (a lossy link's bursts pass)

    def __post_init__(self) -> None:
        require(0 < self.fix_hold_after_s < self.fix_hover_after_s < self.fix_land_after_s,
                "fix_hold_after_s", "need 0 < fix_hold < fix_hover < fix_land (_after_s)")
        require(self.fixes_to_resume >= 1, "fixes_to_resume", "must be at least 1")
        require(self.telemetry_rate_hz > 0, "telemetry_rate_hz", "must be positive")
        require(self.telemetry_stale_periods >= 1, "telemetry_stale_periods", "must be at least 1")
        require(self.telemetry_hover_after_s < self.telemetry_land_after_s,
                "telemetry_hover_after_s", "must be less than telemetry_land_after_s")
        require(self.progress_window_s > 0, "progress_window_s", "must be positive")
        require(self.geofence_margin_m >= 0, "geofence_margin_m", "must not be negative")
        require(self.breach_land_after_s >= 0, "breach_land_after_s", "must not be negative")
        for key in ("model_horizon_s", "model_error_mps", "model_error_ratio", "model_persist_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        require(self.model_window_s > self.model_horizon_s, "model_window_s",
                "must be longer than model_horizon_s")


@dataclass(frozen=True, slots=True)
class Geofence:
    """The room bounds shrunk by the margin: setpoints are clipped to it, poses checked."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    def contains(self, x_m: float, y_m: float) -> bool:
        return self.x_min_m <= x_m <= self.x_max_m and self.y_min_m <= y_m <= self.y_max_m

    def clip(self, x_m: float, y_m: float) -> tuple[float, float]:
        return (min(max(x_m, self.x_min_m), self.x_max_m),
                min(max(y_m, self.y_min_m), self.y_max_m))


@dataclass(frozen=True, slots=True)
class Verdict:
    action: Action
    reasons: tuple[str, ...]  # e.g. ("localization_stale", "no_progress")


class SafetySupervisor:
    """Call `observe_*` as inputs arrive and `assess(now_s)` once per tick."""

    def __init__(self, params: SafetyParams, fence: Geofence, start_s: float) -> None:
        self.params = params
        self.fence = fence
        self._last_fix_s = start_s
        self._last_telemetry_s = start_s
        self._good_fixes_in_row = 0
        self._localization_lost = False  # a loss long enough to need fixes_to_resume
        self._breach_since_s: float | None = None
        self._progress: deque[tuple[float, float]] = deque()
        self._land_reason: str | None = None

    def observe_fix(self, time_s: float, ok: bool) -> None:
        """A camera frame was processed: `ok` if it gave a usable tile fix."""
        if not ok:
            self._good_fixes_in_row = 0
            return
        self._good_fixes_in_row += 1
        if not self._localization_lost or self._good_fixes_in_row >= self.params.fixes_to_resume:
            self._localization_lost = False
            self._last_fix_s = max(self._last_fix_s, time_s)

    def observe_telemetry(self, time_s: float) -> None:
        self._last_telemetry_s = max(self._last_telemetry_s, time_s)

    def observe_progress(self, time_s: float, progress_m: float) -> None:
        """Distance travelled along the current path (resets with `reset_progress`)."""
        if math.isfinite(progress_m):
            self._progress.append((time_s, progress_m))

    def reset_progress(self) -> None:
        """A new path (or a hover by design) starts a new progress window."""
        self._progress.clear()

    def assess(self, now_s: float, x_m: float, y_m: float, *, moving: bool) -> Verdict:
        """The action for this tick; `moving` is whether the mission wants the drone to move."""
        p = self.params
        reasons: list[str] = []
        action = Action.NONE

        def escalate(to: Action, reason: str) -> None:
            nonlocal action
            reasons.append(reason)
            action = max(action, to)

        fix_age_s = now_s - self._last_fix_s
        if fix_age_s >= p.fix_hover_after_s and not self._localization_lost:
            self._localization_lost = True
            self._good_fixes_in_row = 0
        if fix_age_s >= p.fix_land_after_s:
            self._latch_land("localization_lost")
            reasons.append("localization_lost")
        elif fix_age_s >= p.fix_hover_after_s:
            escalate(Action.HOVER, "localization_lost")
        elif fix_age_s >= p.fix_hold_after_s:
            escalate(Action.HOLD, "localization_stale")

        telemetry_age_s = now_s - self._last_telemetry_s
        if telemetry_age_s >= p.telemetry_land_after_s:
            self._latch_land("telemetry_lost")
            reasons.append("telemetry_lost")
        elif telemetry_age_s >= p.telemetry_hover_after_s:
            escalate(Action.HOVER, "telemetry_lost")
        elif telemetry_age_s >= p.telemetry_stale_periods / p.telemetry_rate_hz:
            escalate(Action.HOLD, "telemetry_stale")

        if moving and self._stalled(now_s):
            escalate(Action.HOVER, "no_progress")

        if math.isfinite(x_m) and math.isfinite(y_m) and self.fence.contains(x_m, y_m):
            self._breach_since_s = None
        else:
            if self._breach_since_s is None:
                self._breach_since_s = now_s
            if now_s - self._breach_since_s >= p.breach_land_after_s:
                self._latch_land("geofence_breach")
                reasons.append("geofence_breach")
            else:
                escalate(Action.HOVER, "geofence_breach")

        if self._land_reason is not None:
            others = tuple(r for r in dict.fromkeys(reasons) if r != self._land_reason)
            return Verdict(Action.LAND, (self._land_reason, *others))
        return Verdict(action, tuple(reasons))

    def _latch_land(self, reason: str) -> None:
        if self._land_reason is None:
            self._land_reason = reason

    def _stalled(self, now_s: float) -> bool:
        window = self.params.progress_window_s
        while len(self._progress) > 1 and self._progress[1][0] <= now_s - window:
            self._progress.popleft()
        if not self._progress or now_s - self._progress[0][0] < window:
            return False  # not watched for a whole window yet
        return self._progress[-1][1] - self._progress[0][1] < self.params.progress_min_m
