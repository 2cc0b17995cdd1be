"""The identified AR.Drone 2.0 plant, eq. (1) of the paper.

    H_x(s) = H_y(s) = 7.27 / (1.05 s + 1) e^{-0.1 s}          command -> velocity [m/s]
    H_altitude(s)   = 0.72 / (s (0.23 s + 1)) e^{-0.1 s}      command -> altitude [m]
    H_yaw(s)        = 2.94 / (s (0.031 s + 1)) e^{-0.1 s}     command -> yaw [rad]

Two forms of each: `continuous_tf` (python-control, optionally with a Padé approximation of
the dead time) for analysis, and `DiscretePlant`, the exact zero-order-hold discretisation
with the dead time kept as a pure delay of input samples, which the emulator and the tests
step. The delay need not be a whole number of samples: 0.1 s at 66.7 ms is 1.5 samples, and
the fractional part is handled exactly (Åström & Wittenmark, "Computer-Controlled Systems",
sec. 2.3): with delay = (d - 1) T + tau, 0 < tau <= T,

    x[k+1] = Phi x[k] + Gamma1 u[k-d] + Gamma0 u[k-d+1]
    Phi = e^{A T},  Gamma0 = int_0^{T-tau} e^{A s} ds B,
    Gamma1 = e^{A (T-tau)} int_0^{tau} e^{A s} ds B
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
import scipy.linalg

from groundstation.config import require

if TYPE_CHECKING:
    import control

Axis = Literal["x", "y", "altitude", "yaw"]
AXES: tuple[Axis, ...] = ("x", "y", "altitude", "yaw")


@dataclass(frozen=True, slots=True)
class AxisPlant:
    """K / (tau s + 1) e^{-delay s}, times 1/s when `integrating` (altitude and yaw)."""

    gain: float
    time_constant_s: float
    delay_s: float
    integrating: bool

    def __post_init__(self) -> None:
        require(self.gain > 0, "gain", "must be positive")
        require(self.time_constant_s > 0, "time_constant_s", "must be positive")
        require(self.delay_s >= 0, "delay_s", "must not be negative")


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Eq. (1), and the sample period each axis was identified at (66 ms; 5 ms for yaw)."""

    x: AxisPlant = AxisPlant(7.27, 1.05, 0.1, integrating=False)
    y: AxisPlant = AxisPlant(7.27, 1.05, 0.1, integrating=False)
    altitude: AxisPlant = AxisPlant(0.72, 0.23, 0.1, integrating=True)
    yaw: AxisPlant = AxisPlant(2.94, 0.031, 0.1, integrating=True)

    def axis(self, name: Axis) -> AxisPlant:
        plant: AxisPlant = getattr(self, name)
        return plant


def position_plant(plant: AxisPlant) -> AxisPlant:
    """H(s) / s: a velocity plant (x, y) followed by the integration that makes position.

    The position loops of eq. (8) close around this: C_x acts on position error while H_x
    maps the command to velocity. Its `DiscretePlant` gives position as `.output` and the
    velocity of `plant` as `.rate`, both exact at the samples.
    """
    if plant.integrating:
        raise ValueError("position_plant expects a velocity plant (integrating=False)")
    return dataclasses.replace(plant, integrating=True)


def state_space(plant: AxisPlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the delay-free part. States: [output] or [output, output rate]."""
    k, tau = plant.gain, plant.time_constant_s
    if plant.integrating:
        a = np.array([[0.0, 1.0], [0.0, -1.0 / tau]])
        b = np.array([0.0, k / tau])
        c = np.array([1.0, 0.0])
    else:
        a = np.array([[-1.0 / tau]])
        b = np.array([k / tau])
        c = np.array([1.0])
    return a, b, c


def continuous_tf(plant: AxisPlant, pade_order: int | None = None) -> control.TransferFunction:
    """The continuous transfer function; the dead time as a Padé approximant when asked."""
    import control  # here, for the analysis only: the flight core steps no python-control

    den = [plant.time_constant_s, 1.0, 0.0] if plant.integrating else [plant.time_constant_s, 1.0]
    tf = control.tf([plant.gain], den)
    if pade_order is not None and plant.delay_s > 0:
        num, pden = control.pade(plant.delay_s, pade_order)
        tf = tf * control.tf(num, pden)
    return tf


def _zoh_integrals(a: np.ndarray, b: np.ndarray, t_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(e^{A t}, int_0^t e^{A s} ds B) from one matrix exponential of the augmented matrix."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    e = scipy.linalg.expm(aug * t_s)
    return e[:n, :n], e[:n, n]


_Floats = tuple[float, ...]


class DiscretePlant:
    """Exact ZOH model of one axis at period `dt_s`, stepped one input sample at a time."""

    def __init__(self, plant: AxisPlant, dt_s: float) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        self.plant = plant
        self.dt_s = dt_s
        a, b, self._c = state_space(plant)
        # delay = (d - 1) T + tau with 0 < tau <= T; a delay-free plant is d = 0.
        samples = plant.delay_s / dt_s
        whole = math.ceil(samples - 1e-9)
        self._d = max(whole, 0)
        tau = plant.delay_s - (self._d - 1) * dt_s if self._d > 0 else dt_s
        self._phi, _ = _zoh_integrals(a, b, dt_s)
        phi_rest, gamma0 = _zoh_integrals(a, b, dt_s - tau)
        _, int_tau = _zoh_integrals(a, b, tau)
        self._gamma0 = gamma0
        self._gamma1 = phi_rest @ int_tau
        self._x = np.zeros(a.shape[0])
        # One state (the velocity axes) or two (the integrating ones) and a delay: `step`
        # does the arrays' operations on floats, in their order, 5-10 times faster (the
        # emulator steps four axes at 200 Hz).
        self._floats: tuple[_Floats, _Floats, _Floats, _Floats] | None = (
            (tuple(self._phi.ravel().tolist()), tuple(self._gamma1.tolist()),
             tuple(self._gamma0.tolist()), tuple(self._c.tolist()))
            if a.shape[0] <= 2 and self._d > 0 else None)
        # After step k appends u[k]: _inputs[0] is u[k-d] and _inputs[1] is u[k-d+1].
        self._inputs: deque[float] = deque([0.0] * (self._d + 1), maxlen=self._d + 1)

    @property
    def delay_samples(self) -> float:
        return self.plant.delay_s / self.dt_s

    @property
    def output(self) -> float:
        """y[k] = C x[k]: velocity [m/s], altitude [m] or yaw [rad] relative to the start."""
        return float(self._c @ self._x)

    @property
    def rate(self) -> float:
        """The output's derivative for the integrating axes (climb rate, yaw rate); else 0."""
        return float(self._x[1]) if self.plant.integrating else 0.0

    def frequency_response(
        self, omega_rad_s: np.ndarray, of: Literal["output", "rate"] = "output"
    ) -> np.ndarray:
        """G(e^{j w T}) from u to `.output` (or `.rate`): the exact pulse transfer of `step`.

        From x[k+1] = Phi x[k] + Gamma1 u[k-d] + Gamma0 u[k-d+1] and y[k] = C x[k]:
        G(z) = C (z I - Phi)^{-1} (Gamma1 z^{-d} + Gamma0 z^{1-d}).
        """
        omega = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
        z = np.exp(1j * omega * self.dt_s)
        n = self._phi.shape[0]
        if self._d == 0:
            drive = np.multiply.outer(np.ones_like(z), self._gamma0 + self._gamma1)
        else:
            drive = (
                np.multiply.outer(z ** (-self._d), self._gamma1)
                + np.multiply.outer(z ** (1 - self._d), self._gamma0)
            )
        resolvent = z[:, None, None] * np.eye(n) - self._phi
        state = np.linalg.solve(resolvent, drive[:, :, None])[:, :, 0]
        if of == "rate":
            response: np.ndarray = state[:, 1] if self.plant.integrating else np.zeros_like(z)
            return response
        output: np.ndarray = state @ self._c
        return output

    def reset(self, output: float = 0.0) -> None:
        """Rest at `output` with no input in the pipeline."""
        self._x[:] = 0.0
        self._x[0] = output
        self._inputs.extend([0.0] * (self._d + 1))

    def step(self, u: float) -> float:
        """Apply input u[k] over [kT, (k+1)T) and return y[k+1]. A non-finite u counts as 0."""
        u = u if math.isfinite(u) else 0.0
        if self._floats is not None:
            phi, gamma1, gamma0, c = self._floats
            self._inputs.append(u)
            u_old, u_new = self._inputs[0], self._inputs[1]
            # 0.0 + ...: a matrix product's sum starts at +0.0 (so -0.0 becomes 0.0).
            if len(c) == 1:
                x = 0.0 + phi[0] * float(self._x[0]) + gamma1[0] * u_old + gamma0[0] * u_new
                self._x[0] = x
                return 0.0 + c[0] * x
            x0, x1 = float(self._x[0]), float(self._x[1])
            y0 = (0.0 + phi[0] * x0 + phi[1] * x1) + gamma1[0] * u_old + gamma0[0] * u_new
            y1 = (0.0 + phi[2] * x0 + phi[3] * x1) + gamma1[1] * u_old + gamma0[1] * u_new
            self._x[0], self._x[1] = y0, y1
            return 0.0 + c[0] * y0 + c[1] * y1
        if self._d == 0:
            self._x = self._phi @ self._x + (self._gamma0 + self._gamma1) * u
        else:
            self._inputs.append(u)
            u_old, u_new = self._inputs[0], self._inputs[1]
            self._x = self._phi @ self._x + self._gamma1 * u_old + self._gamma0 * u_new
        return self.output
