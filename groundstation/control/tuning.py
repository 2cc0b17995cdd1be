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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from groundstation.control.params import ControlParams
from groundstation.control.pd import PdGains
from groundstation.control.plant import AXES, Axis, AxisPlant, PlantParams, position_plant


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
