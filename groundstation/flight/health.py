"""The loop's health: does the drone still move the way eq. (1) says it does?

Every telemetry sample of the body velocity is compared with what the velocity model of
eq. (1) (first order plus dead time, the `AxisPlant` of x and of y) predicts for it from
the sample `model_horizon_s` earlier and the commands sent since (each held until the next,
delayed by the model's dead time). Over the last `model_window_s`, for x and y together:

- the change the model predicted, m = predicted - the earlier sample,
- the prediction error r = measured - predicted, so the measured change is d = m + r, and
- what the model leaves unexplained once its change is scaled down to fit: e = d - k m,
  k = sum(d m) / sum(m m) (the response gain) clipped to [0, 1].

The plant no longer fits its model when

    rms(e) > model_error_mps  and  rms(e) > model_error_ratio * rms(m)

in every window for `model_persist_s` on end: the first above the flow sensor's noise, a
hover's drift and a lossy link's misses, the second a departure that grows with what the
loop asks of the drone, the third longer than a lossy link's worst burst of misses (a wrong
plant's error grows swing after swing, it does not pass). Why scaled down: a
command the link lost (or delivered late) leaves the drone flying the one before, so it
makes less of the predicted change, in the predicted shape: k < 1 absorbs it. A plant the
loop does not fit answers in another shape (a faster plant under a loop tuned for eq. (1)
rings at its own period, out of phase with the prediction), or more than predicted (k > 1,
not absorbed): e grows like m. A slower, weaker plant (the loop then only sluggish) parts
much less (docs/control.md, "The loop's health", has the figures). The flight core then
hovers and lands (`model_mismatch`).
Pure: time is an argument.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, replace

from groundstation.control.plant import AxisPlant
from groundstation.flight.safety import SafetyParams


@dataclass(frozen=True, slots=True)
class HealthReport:
    """The monitor's figures over the window, and whether they part beyond the limits."""

    error_rms_mps: float  # rms(r)
    motion_rms_mps: float  # rms(m)
    response_gain: float  # sum(d m) / sum(m m), d = m + r the measured change: 1 fits
    unexplained_rms_mps: float  # rms(e), e = d - k m, k the response gain clipped to [0, 1]
    mismatch: bool


class HealthMonitor:
    """Feed `command` once per tick (what was sent) and `velocity` per telemetry sample;
    `report()` says how the model fits now."""

    def __init__(self, params: SafetyParams, plant_x: AxisPlant, plant_y: AxisPlant) -> None:
        self.horizon_s, self.window_s = params.model_horizon_s, params.model_window_s
        self.error_mps, self.error_ratio = params.model_error_mps, params.model_error_ratio
        self.persist_s = params.model_persist_s
        self._plants = (plant_x, plant_y)
        longest_delay_s = max(plant_x.delay_s, plant_y.delay_s)
        self._keep_s = self.window_s + self.horizon_s + longest_delay_s + 1.0
        self._commands: deque[tuple[float, float, float]] = deque()  # (t, forward, left)
        self._samples: deque[tuple[float, float, float]] = deque()  # (t, vx, vy)
        self._terms: deque[tuple[float, float, float, float]] = deque()  # (t, mm, rr, rm)
        self._parted_since_s: float | None = None  # the windows past the limits: since when

    def command(self, time_s: float, forward: float, left: float) -> None:
        """The command sent at `time_s`, held until the next one."""
        self._commands.append((time_s, forward, left))
        while len(self._commands) > 1 and self._commands[1][0] < time_s - self._keep_s:
            self._commands.popleft()

    def reset(self) -> None:
        """Forget everything (a hover by order, a landing: no commands of the loop's)."""
        self._commands.clear()
        self._samples.clear()
        self._terms.clear()
        self._parted_since_s = None

    def velocity(self, time_s: float, vx_mps: float, vy_mps: float) -> None:
        """A body-velocity sample: predicted from the one `horizon_s` before it."""
        if self._samples and time_s <= self._samples[-1][0]:
            return
        self._samples.append((time_s, vx_mps, vy_mps))
        base = None
        while self._samples and self._samples[0][0] <= time_s - self.horizon_s:
            base = self._samples.popleft()
        if base is None:
            return
        self._samples.appendleft(base)  # the base of the next samples' predictions too
        mm = rr = rm = 0.0
        for axis, measured in ((0, vx_mps), (1, vy_mps)):
            predicted = self._predict(axis, base[0], base[1 + axis], time_s)
            if predicted is None:
                return
            r, m = measured - predicted, predicted - base[1 + axis]
            mm, rr, rm = mm + m * m, rr + r * r, rm + r * m
        self._terms.append((time_s, mm, rr, rm))
        while self._terms and self._terms[0][0] < time_s - self.window_s:
            self._terms.popleft()
        if not self._figures().mismatch:
            self._parted_since_s = None
        elif self._parted_since_s is None:
            self._parted_since_s = time_s

    def report(self) -> HealthReport:
        """The newest window's figures; a mismatch once the windows have been past the
        limits for `model_persist_s` on end (a lossy link's bursts pass sooner)."""
        figures = self._figures()
        since_s = self._parted_since_s
        held = since_s is not None and self._terms[-1][0] - since_s >= self.persist_s
        return replace(figures, mismatch=held)

    def _figures(self) -> HealthReport:
        """The newest window's figures, `mismatch` whether they are past the limits."""
        n = 2 * len(self._terms)
        if n == 0 or self._terms[-1][0] - self._terms[0][0] < self.window_s - self.horizon_s:
            return HealthReport(0.0, 0.0, 1.0, 0.0, mismatch=False)  # not a whole window yet
        mm = sum(t[1] for t in self._terms)
        rr = sum(t[2] for t in self._terms)
        rm = sum(t[3] for t in self._terms)
        gain = 1.0 + rm / mm if mm > 0 else 1.0
        # e = r + s m with s = 1 - k: the part of the change the drone left out, in the
        # model's shape (a lost command's), is not held against the model
        shortfall = 1.0 - min(max(gain, 0.0), 1.0)
        unexplained_sq = max(rr + 2.0 * shortfall * rm + shortfall * shortfall * mm, 0.0)
        unexplained = math.sqrt(unexplained_sq / n)
        motion = math.sqrt(mm / n)
        mismatch = unexplained > self.error_mps and unexplained > self.error_ratio * motion
        return HealthReport(math.sqrt(rr / n), motion, gain, unexplained, mismatch)

    def _predict(self, axis: int, start_s: float, start_mps: float, end_s: float
                 ) -> float | None:
        """Eq. (1) from `start_mps` at `start_s` to `end_s` under the delayed commands; None
        without the commands to do it."""
        plant = self._plants[axis]
        commands = self._commands
        if not commands or commands[0][0] > start_s - plant.delay_s:
            return None
        v, t = start_mps, start_s
        # From the command acting at `start_s`: the older ones all end by then (a bisection,
        # not a walk through the whole kept history for every sample)
        first = bisect.bisect_right(commands, start_s, key=lambda c: c[0] + plant.delay_s)
        for i in range(max(first - 1, 0), len(commands)):
            sent_s, *values = commands[i]
            acts_from_s = sent_s + plant.delay_s
            acts_until_s = (commands[i + 1][0] + plant.delay_s if i + 1 < len(commands)
                            else math.inf)
            lo, hi = max(t, acts_from_s), min(end_s, acts_until_s)
            if hi <= lo:
                continue
            target = plant.gain * values[axis]
            v = target + (v - target) * math.exp(-(hi - lo) / plant.time_constant_s)
            t = hi
            if t >= end_s:
                break
        return v
