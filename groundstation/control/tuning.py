"""Tuning figures of each loop, with python-control (the role FRTool plays in the paper).

The loop analysed is the one the follower runs, per axis:

    x, y      C(s) = K (1 + T_d s / (T_f s + 1))  on  H_x(s) / s   (position = integral of
              the velocity H_x produces; the derivative path sees the measured velocity)
    altitude  C_altitude on H_altitude;  yaw  C_yaw on H_yaw

with the plant's dead time plus half the loop period, the average lag of the zero-order
hold that keeps each command for one tick (T / 2 = 33 ms at 15 Hz). For python-control the
dead time is a Padé approximant of `pade_order`. The figures:

- open loop L = C P e^{-theta s}: phase margin, gain margin (and in dB), gain crossover;
- closed loop from a step of the position reference with the controller as built (the
  derivative on the measurement, so only K acts on the reference):
  Y / R = K P e^{-theta s} / (1 + C P e^{-theta s}); rise time (10 % to 90 %), overshoot,
  settling time (to within 2 %), from `control.step_info`.

`frequency_sweep.py` checks the margins against the exact delay; `sampled_loop.py` against the
discrete loop itself.

`design_pd` goes the other way, as FRTool's designer does: given a target phase margin and
gain crossover, it finds the K and T_d of eq. (8)'s form K (T_d s + 1) (the filter, limits
and rate limit kept as configured) that meet both on the chosen view of the loop, "sampled"
(the loop as built, `sampled_loop.py`: hold, filter and dead time exact) or "continuous"
(the paper's FRTool view: the plant's dead time exact, no hold, no filter). The phase of L at
w_c does not depend on K and grows with T_d (the lead atan((T_f + T_d) w) - atan(T_f w)),
so T_d is the root of one scalar equation (`scipy.optimize.brentq`), and K then makes
|L(j w_c)| = 1.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np
import scipy.optimize

from groundstation.control.frequency_sweep import (
    Margins,
    exact_delay_loop,
    margins_from_response,
    sweep_grid,
)
from groundstation.control.params import ControlParams
from groundstation.control.pd import PdGains
from groundstation.control.plant import AXES, Axis, AxisPlant, PlantParams, position_plant
from groundstation.control.sampled_loop import sampled_loop_response
from groundstation.errors import InputError


@dataclass(frozen=True, slots=True)
class LoopFigures:
    """What `groundstation tune` reports for one axis. An absent crossing is inf or NaN."""

    phase_margin_deg: float
    gain_margin: float
    gain_margin_db: float
    crossover_rad_s: float
    phase_crossover_rad_s: float
    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float


def regulated_plant(axis: Axis, plant_params: PlantParams) -> AxisPlant:
    """The plant the axis's PD closes its loop around: position for x and y."""
    plant = plant_params.axis(axis)
    return position_plant(plant) if axis in ("x", "y") else plant


def loop_delay_s(plant: AxisPlant, loop_period_s: float) -> float:
    """The plant's dead time plus the zero-order hold's mean lag of half a period."""
    return plant.delay_s + loop_period_s / 2.0


def controller_tf(gains: PdGains) -> control.TransferFunction:
    """K (1 + T_d s / (T_f s + 1)), the feedback path of the PD."""
    tf_s = gains.derivative_filter_s
    derivative = control.tf([gains.derivative_time_s, 0.0], [tf_s, 1.0])
    return gains.gain * (1 + derivative)


def plant_tf(plant: AxisPlant, delay_s: float, pade_order: int) -> control.TransferFunction:
    """The plant with dead time `delay_s` as a Padé approximant."""
    delay_free = control.tf([plant.gain], [plant.time_constant_s, 1.0])
    if plant.integrating:
        delay_free = delay_free * control.tf([1.0], [1.0, 0.0])
    if delay_s <= 0:
        return delay_free
    return delay_free * control.tf(*control.pade(delay_s, pade_order))


def closed_loop_tf(
    plant: AxisPlant, gains: PdGains, delay_s: float, pade_order: int
) -> control.TransferFunction:
    """Y / R with the derivative on the measurement: K P / (1 + C P)."""
    p = plant_tf(plant, delay_s, pade_order)
    return control.minreal(gains.gain * control.feedback(p, controller_tf(gains)), verbose=False)


def analyse_loop(
    plant: AxisPlant, gains: PdGains, delay_s: float, pade_order: int
) -> LoopFigures:
    """Margins (python-control `margin`) and step figures (`step_info`) of one loop."""
    loop = controller_tf(gains) * plant_tf(plant, delay_s, pade_order)
    gm, pm, w180, wc = control.margin(loop)
    closed = closed_loop_tf(plant, gains, delay_s, pade_order)
    times = step_times_s(closed)
    info = control.step_info(closed, timepts=times, SettlingTimeThreshold=0.02)
    gm = float(gm) if gm is not None and math.isfinite(gm) else math.inf
    return LoopFigures(
        phase_margin_deg=float(pm),
        gain_margin=gm,
        gain_margin_db=20.0 * math.log10(gm) if math.isfinite(gm) else math.inf,
        crossover_rad_s=float(wc) if math.isfinite(wc) else math.nan,
        phase_crossover_rad_s=float(w180) if math.isfinite(w180) else math.nan,
        rise_time_s=float(info["RiseTime"]),
        overshoot_pct=float(info["Overshoot"]),
        settling_time_s=float(info["SettlingTime"]),
    )


def step_times_s(closed: control.TransferFunction) -> np.ndarray:
    """A time grid for the step response: ten times the slowest closed-loop time constant."""
    slowest = min(abs(p.real) for p in control.poles(closed) if abs(p.real) > 1e-9)
    times: np.ndarray = np.linspace(0.0, min(max(10.0 / slowest, 2.0), 200.0), 8001)
    return times


def analyse(params: ControlParams, plant_params: PlantParams) -> dict[Axis, LoopFigures]:
    """`analyse_loop` of every axis, as configured, keyed x, y, altitude, yaw."""
    figures = {}
    for axis in AXES:
        plant = regulated_plant(axis, plant_params)
        delay = loop_delay_s(plant, params.loop_period_s)
        figures[axis] = analyse_loop(plant, params.pd(axis), delay, params.pade_order)
    return figures


DesignView = Literal["sampled", "continuous"]
_MOST_DERIVATIVE_RADIANS = 100.0  # T_d w_c beyond this adds under 0.6 deg of lead


@dataclass(frozen=True, slots=True)
class PdDesign:
    """The gains `design_pd` chose, and the margins of their loop in the design's view."""

    gains: PdGains
    margins: Margins


def design_loop_response(plant: AxisPlant, gains: PdGains, loop_period_s: float,
                         view: DesignView, omega_rad_s: np.ndarray) -> np.ndarray:
    """L of `gains` on `plant` (its dead time the whole loop's, latency included) in `view`."""
    if view == "sampled":
        return sampled_loop_response(plant, gains, loop_period_s, omega_rad_s)
    unfiltered = dataclasses.replace(gains, derivative_filter_s=0.0)
    return exact_delay_loop(plant, unfiltered, plant.delay_s, omega_rad_s)


def design_pd(plant: AxisPlant, base: PdGains, phase_margin_deg: float,
              crossover_rad_s: float, loop_period_s: float, view: DesignView) -> PdDesign:
    """K and T_d for `phase_margin_deg` at `crossover_rad_s`; an `InputError` if no PD of
    this form reaches them. A loop with the margin to spare already at T_d = 0 gets T_d = 0
    (a PD cannot take phase away): its margin is then the larger one reported."""
    nyquist = math.pi / loop_period_s
    if view == "sampled" and crossover_rad_s > 0.5 * nyquist:
        raise InputError(f"crossover {crossover_rad_s:g} rad/s: above half the Nyquist "
                         f"frequency ({0.5 * nyquist:.3g} rad/s) of the {loop_period_s:.4g} s "
                         f"loop")
    # From well below the crossover, so the unwrapped phase at the crossover is the true one.
    omega = np.geomspace(crossover_rad_s / 1000.0, crossover_rad_s, 400)

    def unit(derivative_time_s: float) -> PdGains:
        return dataclasses.replace(base, gain=1.0, derivative_time_s=derivative_time_s)

    def shortfall_deg(derivative_time_s: float) -> float:
        loop = design_loop_response(plant, unit(derivative_time_s), loop_period_s, view, omega)
        return 180.0 + math.degrees(float(np.unwrap(np.angle(loop))[-1])) - phase_margin_deg

    most = _MOST_DERIVATIVE_RADIANS / crossover_rad_s
    if shortfall_deg(most) < 0.0:
        raise InputError(
            f"phase margin {phase_margin_deg:g} deg at {crossover_rad_s:g} rad/s: a PD "
            f"K (T_d s + 1) reaches at most {phase_margin_deg + shortfall_deg(most):.1f} deg "
            f"there on this plant; ask less margin or a lower crossover")
    derivative_time = (0.0 if shortfall_deg(0.0) >= 0.0 else
                       float(scipy.optimize.brentq(shortfall_deg, 0.0, most, xtol=1e-7)))
    at_crossover = design_loop_response(plant, unit(derivative_time), loop_period_s, view,
                                        np.array([crossover_rad_s]))
    gains = dataclasses.replace(base, gain=1.0 / float(np.abs(at_crossover[0])),
                                derivative_time_s=derivative_time)
    grid = (sweep_grid(crossover_rad_s / 100.0, 0.999 * nyquist, 4001) if view == "sampled"
            else sweep_grid(crossover_rad_s / 100.0, crossover_rad_s * 100.0, 4001))
    margins = margins_from_response(
        grid, design_loop_response(plant, gains, loop_period_s, view, grid))
    return PdDesign(gains, margins)
