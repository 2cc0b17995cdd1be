"""Eq. (1)'s model structure fitted to an excitation log, one axis at a time.

Per axis, the model is K / (tau s + 1) e^{-theta s}, times 1/s for an integrating axis
(altitude, yaw), simulated exactly as the ground station's `DiscretePlant` steps it: the
zero-order hold of the logged commands, the dead time (a fractional number of samples
included). The fit is the prediction-error method (Ljung, "System Identification", 2nd ed.,
ch. 7) with an output-error noise model, for which the one-step predictor is the simulation
itself: minimise sum (y[k] - y0 - K g(tau, theta) * u[k])^2 over (K, tau, theta, y0), y0 the
output at the start. In closed loop (a hold loop running during the experiment) this stays
unbiased as long as the measurement noise does not feed back into the command.

1. A grid over (tau, theta): the output is linear in K and y0, so each grid point is one
   simulation and a linear least-squares solve (the cost then depends on tau and theta only).
   The grid finds the dead time among the local minima that a sampled delay makes.
2. `scipy.optimize.least_squares` (trust region reflective, bounds keep tau > 0, theta >= 0)
   from the best grid point refines all four jointly and gives the Jacobian J at the optimum.
3. 95 % intervals from cov = s^2 (J^T J)^{-1}, s^2 the residual variance (an asymptotic,
   white-noise figure: coloured disturbances make the true spread wider).
4. The fit on held-out data: the last 30 % of the record, simulated on from the whole
   record's commands, NRMSE fit = 100 (1 - |y - y_sim| / |y - mean(y)|) % (MATLAB's
   `compare`); 100 % is perfect, 0 % no better than the mean.

Why scipy rather than a system-identification package: the structure is fixed (three
physical parameters and a fractional dead time, simulated by the same `DiscretePlant` that
flies), which general packages (SIPPY, harold) parametrise as polynomials in z with an
integer delay; recovering tau and theta from those would be a second, lossy step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal

from groundstation.control.plant import AxisPlant, DiscretePlant
from groundstation.errors import InputError
from groundstation.identification.log import AxisRecord

MIN_DURATION_S = 10.0
MIN_SAMPLES = 100
SATURATED_AT = 0.999  # |command| this close to 1: the drone's own limits act
MAX_SATURATED_FRACTION = 0.02
MIN_INPUT_STD = 1e-3  # of the normalized command: below this the axis was not excited
ESTIMATION_FRACTION = 0.7
MAX_DELAY_S = 1.0
DELAY_GRID_S = 0.05
_Z95 = 1.959964


@dataclass(frozen=True)
class AxisFit:
    """One axis identified: the model, its 95 % intervals, and the data it was fitted to."""

    record: AxisRecord
    plant: AxisPlant
    gain_ci95: tuple[float, float]
    time_constant_s_ci95: tuple[float, float]
    delay_s_ci95: tuple[float, float]
    fit_pct: float  # NRMSE fit on the held-out samples
    estimation_samples: int
    simulated: np.ndarray  # the model's output over the whole record


def check_record(record: AxisRecord) -> None:
    """An `InputError` naming the axis if its data cannot identify anything."""
    n, period = record.t_s.size, record.sample_period_s
    where = f"axis {record.axis}"
    if n == 0:
        raise InputError(f"{where}: no samples in the log")
    duration = n * period
    if n < MIN_SAMPLES or duration < MIN_DURATION_S:
        raise InputError(f"{where}: too short ({n} samples, {duration:.1f} s); identification "
                         f"needs at least {MIN_SAMPLES} samples and {MIN_DURATION_S:g} s")
    steps = np.diff(record.t_s)
    if np.any(steps <= 0) or abs(float(np.median(steps)) - period) > 0.05 * period:
        raise InputError(f"{where}: samples not in time order every {period:g} s "
                         f"(median step {float(np.median(steps)):.4g} s)")
    if float(np.std(record.input)) < MIN_INPUT_STD:
        raise InputError(f"{where}: no excitation (input standard deviation "
                         f"{float(np.std(record.input)):.2g})")
    if float(np.ptp(record.output)) == 0.0:
        raise InputError(f"{where}: the output never changes (a sensor that is not reporting?)")
    saturated = float(np.mean(np.abs(record.input) >= SATURATED_AT))
    if saturated > MAX_SATURATED_FRACTION:
        raise InputError(f"{where}: input saturated at +-1 in {100 * saturated:.0f} % of the "
                         f"samples (at most {100 * MAX_SATURATED_FRACTION:g} %): lower the "
                         f"excitation amplitude")


def simulate(plant: AxisPlant, sample_period_s: float, commands: np.ndarray,
             start: float = 0.0) -> np.ndarray:
    """y[k] = start + the response from rest to commands[0 .. k-1], exactly as
    `DiscretePlant` steps it (`start`: where an integrating output begins, the measurement's
    offset for the others)."""
    numerator, denominator = pulse_transfer(plant, sample_period_s)
    simulated: np.ndarray = start + scipy.signal.lfilter(numerator, denominator, commands)
    return simulated


def pulse_transfer(plant: AxisPlant, sample_period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) in powers of z^-1 of `DiscretePlant`'s pulse transfer function.

    The denominator has the discrete poles e^{-T/tau} (and 1 for an integrator); the
    numerator is the first samples of the plant's own impulse response g (g[0] = 0: the
    output follows the command a sample later) convolved with it: a rational G makes
    g * a finite, d + n + 1 terms long for a dead time of d samples and n poles.
    """
    poles = [math.exp(-sample_period_s / plant.time_constant_s)]
    if plant.integrating:
        poles.append(1.0)
    denominator = np.poly(poles)
    length = math.ceil(plant.delay_s / sample_period_s - 1e-9) + len(poles) + 2
    model = DiscretePlant(plant, sample_period_s)
    impulse = np.array([0.0, model.step(1.0)] + [model.step(0.0) for _ in range(length - 2)])
    numerator: np.ndarray = np.convolve(impulse, denominator)[:length]
    return numerator, denominator


def nrmse_fit_pct(measured: np.ndarray, simulated: np.ndarray) -> float:
    """100 (1 - |y - y_sim| / |y - mean(y)|)."""
    spread = float(np.linalg.norm(measured - np.mean(measured)))
    if spread == 0.0:
        return -math.inf
    return 100.0 * (1.0 - float(np.linalg.norm(measured - simulated)) / spread)


def fit_axis(record: AxisRecord, integrating: bool) -> AxisFit:
    """The model of `record.axis` with structure `integrating`, fitted as the module says."""
    check_record(record)
    period = record.sample_period_s
    split = round(ESTIMATION_FRACTION * record.t_s.size)
    u, y = record.input[:split], record.output[:split]

    def unit_response(tau_s: float, delay_s: float, commands: np.ndarray) -> np.ndarray:
        return simulate(AxisPlant(1.0, tau_s, delay_s, integrating), period, commands)

    def linear_fit(tau_s: float, delay_s: float) -> tuple[float, np.ndarray]:
        basis = np.column_stack((unit_response(tau_s, delay_s, u), np.ones_like(u)))
        coefficients, *_ = np.linalg.lstsq(basis, y, rcond=None)
        return float(np.sum((basis @ coefficients - y) ** 2)), coefficients

    duration = split * period
    max_delay = min(MAX_DELAY_S, duration / 5.0)
    # Coarse: the cost's local minima in theta are as wide as the excitation's shortest hold
    # (several samples), and the refinement below is continuous.
    delays = np.arange(0.0, max_delay + 1e-12, max(period, DELAY_GRID_S))
    taus = np.geomspace(max(period / 5.0, 0.002), duration / 3.0, 8)
    _, tau0, delay0 = min((linear_fit(tau, delay)[0], tau, delay)
                          for tau in taus for delay in delays)
    _, (gain0, start0) = linear_fit(tau0, delay0)

    def residuals(p: np.ndarray) -> np.ndarray:
        gain, tau, delay, start = p
        out: np.ndarray = start + gain * unit_response(tau, delay, u) - y
        return out

    lower = [-np.inf, taus[0] / 2.0, 0.0, -np.inf]
    upper = [np.inf, taus[-1] * 2.0, max_delay, np.inf]
    first = np.clip([gain0, tau0, delay0, start0], np.add(lower, 1e-12), np.subtract(upper,
                                                                                    1e-12))
    result = scipy.optimize.least_squares(residuals, first, bounds=(lower, upper),
                                          x_scale="jac", diff_step=1e-4)
    gain, tau, delay, start = (float(v) for v in result.x)
    half = _half_widths(result.jac, result.fun)
    if not gain - half[0] > 0:
        raise InputError(f"axis {record.axis}: the fitted gain {gain:.3g} +- {half[0]:.2g} is "
                         f"not clearly positive: is the output the one this axis's command "
                         f"moves?")
    plant = AxisPlant(gain, tau, delay, integrating)
    simulated = simulate(plant, period, record.input, start)
    return AxisFit(
        record=record,
        plant=plant,
        gain_ci95=(gain - half[0], gain + half[0]),
        time_constant_s_ci95=(tau - half[1], tau + half[1]),
        delay_s_ci95=(max(0.0, delay - half[2]), delay + half[2]),
        fit_pct=nrmse_fit_pct(record.output[split:], simulated[split:]),
        estimation_samples=split,
        simulated=simulated,
    )


def _half_widths(jacobian: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """1.96 standard errors of each parameter from J at the optimum (inf if not identified)."""
    dof = max(residual.size - jacobian.shape[1], 1)
    variance = float(residual @ residual) / dof
    try:
        covariance = variance * np.linalg.inv(jacobian.T @ jacobian)
    except np.linalg.LinAlgError:
        return np.full(jacobian.shape[1], math.inf)
    half: np.ndarray = _Z95 * np.sqrt(np.abs(np.diag(covariance)))
    return half
