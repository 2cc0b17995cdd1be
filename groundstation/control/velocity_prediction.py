"""The measured velocity brought up to the tick: eq. (1) run on the commands already sent.

The x and y loops are designed (section 3 of docs/control.md) for a dead time of the plant's
delay plus half a tick; a telemetry sample that is `age_s` old when the tick runs (the link's
downlink delay, the sample's place between ticks) adds its age to that, and the derivative on
the velocity dominates the loop at crossover: at 5.1 rad/s each 50 ms costs 15 deg of the 49
deg phase margin, so the round trip of a bad network (50-150 ms, reliability plan R7) leaves
35 to 5 deg (20 at its mean) and a disturbance rings. The measured part of the delay is taken
out the way a Smith predictor does: from the sample's time to now, each axis's first-order
lag K / (tau s + 1) is stepped on the command that was acting, the one sent a plant delay
before (before the oldest command kept, the sample is kept as it is).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from groundstation.control.plant import PlantParams

KEPT_S = 1.0  # commands kept: older than this, a sample is too old to bring forward


class VelocityPredictor:
    """Call `predict` then `sent` once per tick; time is the tick count times the period."""

    def __init__(self, plant: PlantParams, loop_period_s: float) -> None:
        self._axes = (plant.x, plant.y)
        self._period_s = loop_period_s
        self._tick = 0
        self._sent: deque[tuple[float, float, float]] = deque()  # (acts_from_s, fwd, left)

    def predict(self, velocity_body: np.ndarray, age_s: float) -> np.ndarray:
        """The body-frame velocity now, from one measured `age_s` ago."""
        if not (math.isfinite(age_s) and 0.0 < age_s <= KEPT_S):
            return velocity_body
        now_s = self._tick * self._period_s
        t_s = now_s - age_s
        v = (float(velocity_body[0]), float(velocity_body[1]))
        acting: tuple[float, float] | None = None  # the command acting at t_s
        for acts_from_s, forward, left in self._sent:
            if acts_from_s >= now_s:
                break
            if acts_from_s > t_s:
                if acting is not None:
                    v = self._lag(v, acting, acts_from_s - t_s)
                t_s = acts_from_s
            acting = (forward, left)
        if acting is not None:
            v = self._lag(v, acting, now_s - t_s)
        return np.array(v)

    def sent(self, forward: float, left: float) -> None:
        """The horizontal command of this tick (zero on a blind tick)."""
        now_s = self._tick * self._period_s
        self._sent.append((now_s + self._axes[0].delay_s, forward, left))
        while len(self._sent) > 1 and self._sent[1][0] <= now_s - KEPT_S:
            self._sent.popleft()  # the newest one acting a whole KEPT_S ago stays
        self._tick += 1

    def _lag(self, v: tuple[float, float], command: tuple[float, float],
             dt_s: float) -> tuple[float, float]:
        """Eq. (1)'s first-order lag of each axis over `dt_s` under a held `command`."""
        (vx, vy), (ux, uy), (x, y) = v, command, self._axes
        return (x.gain * ux + (vx - x.gain * ux) * math.exp(-dt_s / x.time_constant_s),
                y.gain * uy + (vy - y.gain * uy) * math.exp(-dt_s / y.time_constant_s))
