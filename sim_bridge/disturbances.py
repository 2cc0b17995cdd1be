"""Ground-velocity disturbances in the room frame: a constant drift plus gusts.

Gusts are a first-order Gauss-Markov (discrete Ornstein-Uhlenbeck) process per room axis with
stationary standard deviation sigma and correlation time T, exact at any step dt:

    g[k+1] = a g[k] + sigma sqrt(1 - a^2) w[k],   a = exp(-dt / T),   w ~ N(0, 1)

Both act on the ground velocity (what the optical flow and the camera see), not on the
plant's input, so the ground station has to reject them with its position loop.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.config import DriftParams, GustParams


class Wind:
    """Drift and gusts, drawn from their own random stream (`rng`)."""

    def __init__(
        self, drift: DriftParams, gusts: GustParams, dt_s: float, rng: np.random.Generator
    ) -> None:
        self._drift = (drift.vx_mps, drift.vy_mps) if drift.enabled else (0.0, 0.0)
        self._gusts_on = gusts.enabled and gusts.std_mps > 0
        self._a = math.exp(-dt_s / gusts.time_constant_s)
        self._kick = gusts.std_mps * math.sqrt(1.0 - self._a * self._a)
        self._rng = rng
        self._gust = (0.0, 0.0)

    def step(self) -> tuple[float, float]:
        """Advance one physics step; the room-frame ground-velocity disturbance in m/s."""
        if self._gusts_on:
            w = self._rng.standard_normal(2)
            self._gust = (
                self._a * self._gust[0] + self._kick * float(w[0]),
                self._a * self._gust[1] + self._kick * float(w[1]),
            )
        return self._drift[0] + self._gust[0], self._drift[1] + self._gust[1]

    def calm(self) -> None:
        """On the floor the gusts do not move the drone; they start again from zero."""
        self._gust = (0.0, 0.0)
