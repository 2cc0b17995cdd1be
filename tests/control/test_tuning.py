"""The tuning figures: python-control on the Padé model against two independent computations.

1. The exact dead time: a numpy frequency sweep of C(jw) P(jw) e^{-jw theta}.
2. The loop as built: the `DiscretePd` object on the `DiscretePlant` model at 15 Hz, in the
   frequency domain (its measured pulse responses) and in time (a simulated step).
"""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest

from groundstation.control.frequency_sweep import (
    exact_delay_loop,
    margins_from_response,
    sweep_grid,
)
from groundstation.control.params import ControlParams
from groundstation.control.plant import AXES, Axis, PlantParams
from groundstation.control.sampled_loop import sampled_loop_response, sampled_step
from groundstation.control.tuning import (
    LoopFigures,
    analyse,
    analyse_loop,
    closed_loop_tf,
    loop_delay_s,
    regulated_plant,
)

PARAMS = ControlParams()
PLANT = PlantParams()
DT = PARAMS.loop_period_s


@pytest.fixture(scope="module")
def figures() -> dict[Axis, LoopFigures]:
    return analyse(PARAMS, PLANT)


@pytest.mark.parametrize("axis", AXES)
def test_pade_margins_agree_with_the_exact_delay_sweep(
    figures: dict[Axis, LoopFigures], axis: Axis
) -> None:
    plant = regulated_plant(axis, PLANT)
    omega = sweep_grid()
    exact = margins_from_response(
        omega, exact_delay_loop(plant, PARAMS.pd(axis), loop_delay_s(plant, DT), omega)
    )
    f = figures[axis]
    assert f.phase_margin_deg == pytest.approx(exact.phase_margin_deg, abs=0.05)
    assert f.crossover_rad_s == pytest.approx(exact.crossover_rad_s, rel=1e-3)
    assert f.gain_margin == pytest.approx(exact.gain_margin, rel=1e-3)
    assert f.phase_crossover_rad_s == pytest.approx(exact.phase_crossover_rad_s, rel=1e-3)
    assert f.gain_margin_db == pytest.approx(exact.gain_margin_db, abs=0.01)


def test_a_first_order_pade_is_caught_by_the_sweep() -> None:
    # The check has teeth: a first-order Padé misplaces the x loop's phase crossover.
    plant, gains = regulated_plant("x", PLANT), PARAMS.pd_x
    delay = loop_delay_s(plant, DT)
    crude = analyse_loop(plant, gains, delay, pade_order=1)
    omega = sweep_grid()
    exact = margins_from_response(omega, exact_delay_loop(plant, gains, delay, omega))
    assert abs(crude.gain_margin / exact.gain_margin - 1.0) > 0.02


@pytest.mark.realtime
@pytest.mark.parametrize("axis", AXES)
def test_the_sampled_loop_as_built_has_the_reported_margins(
    figures: dict[Axis, LoopFigures], axis: Axis
) -> None:
    plant = regulated_plant(axis, PLANT)
    omega = sweep_grid(1e-3, 0.999 * math.pi / DT, 50_001)
    built = margins_from_response(omega, sampled_loop_response(plant, PARAMS.pd(axis), DT, omega))
    f = figures[axis]
    assert built.phase_margin_deg == pytest.approx(f.phase_margin_deg, abs=2.0)
    assert built.crossover_rad_s == pytest.approx(f.crossover_rad_s, rel=0.03)
    assert built.gain_margin_db == pytest.approx(f.gain_margin_db, abs=1.5)


@pytest.mark.parametrize("axis", AXES)
def test_the_sampled_step_has_the_reported_figures(
    figures: dict[Axis, LoopFigures], axis: Axis
) -> None:
    # A small step, so that neither saturation nor the rate limit acts.
    plant = regulated_plant(axis, PLANT)
    f = figures[axis]
    times, output = sampled_step(plant, PARAMS.pd(axis), DT, 0.01, 3.0 * f.settling_time_s)
    info = control.step_info(output / 0.01, timepts=times)
    one_tick = DT / f.rise_time_s
    assert info["RiseTime"] == pytest.approx(f.rise_time_s, rel=max(0.05, one_tick))
    assert info["Overshoot"] == pytest.approx(f.overshoot_pct, abs=1.0)
    assert info["SettlingTime"] == pytest.approx(f.settling_time_s, rel=0.05, abs=DT)


def test_the_x_loop_is_slow_because_the_derivative_acts_on_the_measurement() -> None:
    # Delay-free, no filter: 1 + C P = 0 with C = 0.45 (1.64 s + 1), P = 7.27 / (s (1.05 s + 1))
    # gives 1.05 s^2 + 6.36526 s + 3.2715 = 0: discriminant 26.77624, poles
    # (-6.36526 -+ 5.174576) / 2.1 = -5.495158 and -0.566992. The slow pole is not cancelled
    # by the PD's zero (-1/1.64) because the reference only sees K.
    gains = dataclasses.replace(PARAMS.pd_x, derivative_filter_s=0.0)
    plant = dataclasses.replace(regulated_plant("x", PLANT), delay_s=0.0)
    poles = np.sort(control.poles(closed_loop_tf(plant, gains, 0.0, PARAMS.pade_order)).real)
    assert poles == pytest.approx([-5.495158, -0.566992], abs=1e-5)
    assert control.zeros(closed_loop_tf(plant, gains, 0.0, PARAMS.pade_order)).size == 0
    figures = analyse_loop(plant, gains, 0.0, PARAMS.pade_order)
    # Dominated by e^{-0.567 t}: 10-90 % in about ln(9) / 0.567 = 3.9 s, no overshoot.
    assert figures.rise_time_s == pytest.approx(math.log(9.0) / 0.567, rel=0.03)
    assert figures.overshoot_pct == pytest.approx(0.0, abs=1e-6)
