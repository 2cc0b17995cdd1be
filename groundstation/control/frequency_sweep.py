"""Stability margins from a sampled frequency response, and the exact-delay loop in numpy.

An independent check of python-control's `margin` on the Padé model: the loop
L(jw) = C(jw) P(jw) e^{-jw theta} is evaluated here with numpy alone, the dead time exactly,
and the margins are read off a dense logarithmic sweep:

- gain crossover w_c: where |L| falls through 1; the phase margin is 180 deg + arg L(j w_c);
- phase crossover w_180: where the continuous (unwrapped) phase falls through -180 deg
  (or -540 deg, ...); the gain margin is 1 / |L(j w_180)|.

With several crossings, the smallest margin is reported (as python-control does). Each
crossing is refined by linear interpolation in log w between the two bracketing samples.
The same reader serves the sampled loop of `sampled_loop.py`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.control.pd import PdGains
from groundstation.control.plant import AxisPlant


@dataclass(frozen=True, slots=True)
class Margins:
    """Phase margin [deg] at the gain crossover [rad/s]; gain margin at the phase crossover.

    Without a phase crossover the gain margin is infinite and its frequency NaN.
    """

    phase_margin_deg: float
    crossover_rad_s: float
    gain_margin: float
    phase_crossover_rad_s: float

    @property
    def gain_margin_db(self) -> float:
        return 20.0 * math.log10(self.gain_margin)


def sweep_grid(
    low_rad_s: float = 1e-3, high_rad_s: float = 1e3, points: int = 200_001
) -> np.ndarray:
    """A logarithmic frequency grid, dense enough for interpolated crossings."""
    grid: np.ndarray = np.logspace(math.log10(low_rad_s), math.log10(high_rad_s), points)
    return grid


def exact_delay_loop(
    plant: AxisPlant, gains: PdGains, delay_s: float, omega_rad_s: np.ndarray
) -> np.ndarray:
    """L(jw) of the PD (its filtered derivative included) on `plant`, delay `delay_s` exact."""
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    controller = gains.gain * (
        1.0 + gains.derivative_time_s * s / (gains.derivative_filter_s * s + 1.0)
    )
    response = plant.gain / (plant.time_constant_s * s + 1.0)
    if plant.integrating:
        response = response / s
    loop: np.ndarray = controller * response * np.exp(-s * delay_s)
    return loop


def margins_from_response(omega_rad_s: np.ndarray, response: np.ndarray) -> Margins:
    """Margins of a loop sampled at increasing `omega_rad_s` (phase unwrapped along it)."""
    omega = np.asarray(omega_rad_s, dtype=float)
    log_w = np.log(omega)
    log_mag = np.log(np.abs(response))
    phase = np.unwrap(np.angle(response))

    pm, wc = math.inf, math.nan
    for i in np.flatnonzero((log_mag[:-1] > 0) & (log_mag[1:] <= 0)):
        t = log_mag[i] / (log_mag[i] - log_mag[i + 1])
        w = math.exp(log_w[i] + t * (log_w[i + 1] - log_w[i]))
        margin = 180.0 + math.degrees(phase[i] + t * (phase[i + 1] - phase[i]))
        if abs(margin) < abs(pm):
            pm, wc = margin, w

    gm, w180 = math.inf, math.nan
    # Distance below -180 deg in turns: crossing an integer from above is a phase crossover.
    turns = -(phase + math.pi) / (2.0 * math.pi)
    for i in np.flatnonzero(np.floor(turns[1:]) > np.floor(turns[:-1])):
        level = math.floor(turns[i + 1])
        t = (level - turns[i]) / (turns[i + 1] - turns[i])
        gain = math.exp(log_mag[i] + t * (log_mag[i + 1] - log_mag[i]))
        if 1.0 / gain < gm:
            gm = 1.0 / gain
            w180 = math.exp(log_w[i] + t * (log_w[i + 1] - log_w[i]))
    return Margins(pm, wc, gm, w180)
