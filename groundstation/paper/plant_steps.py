"""Eq. (1): the step response of each identified plant model, and its 63 % time.

For x and y the response is the velocity itself; altitude and yaw integrate, so their step
response is a ramp and the 63 % time is read on the rate (the lag before the integrator).
A first-order lag with dead time reaches 63 % of its final value at delay + time constant.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from groundstation.control.plant import AXES, DiscretePlant, PlantParams
from groundstation.paper.claims import Claim, Section
from groundstation.paper.figures import new_figure
from groundstation.plots.room import save_figure

FIGURE = "eq1_plant_steps.png"
STEP_DT_S = 0.001  # fine enough to read the 63 % time to a millisecond
DURATION_S = 5.0


def plant_steps(out: Path, plant_params: PlantParams) -> Section:
    fig = new_figure(12, 3.4)
    axes = fig.subplots(1, len(AXES))
    worst_ms = 0.0
    for ax, axis in zip(axes, AXES, strict=True):
        plant = plant_params.axis(axis)
        model = DiscretePlant(plant, STEP_DT_S)
        times = np.arange(0.0, DURATION_S, STEP_DT_S)
        values = []
        for _ in times:
            model.step(1.0)
            values.append(model.rate if plant.integrating else model.output)
        response = np.array(values) / plant.gain
        t63 = float(times[np.argmax(response >= 1.0 - np.exp(-1.0))] + STEP_DT_S)
        expected = plant.delay_s + plant.time_constant_s
        worst_ms = max(worst_ms, abs(t63 - expected) * 1e3)
        ax.plot(times, response)
        ax.axhline(1.0 - np.exp(-1.0), color="grey", lw=0.8, ls=":")
        ax.axvline(t63, color="grey", lw=0.8, ls=":")
        what = "rate" if plant.integrating else "velocity"
        ax.set_title(f"{axis} ({what}): 63 % at {t63:.3f} s", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_xlim(0.0, 4.0 * expected)
    axes[0].set_ylabel("response / gain")
    save_figure(fig, out / FIGURE, dpi=100, format="png")
    claim = Claim("eq1_63pct", "each plant of eq. (1) reaches 63 % at its dead time plus "
                  "time constant", FIGURE, f"largest difference {worst_ms:.1f} ms",
                  worst_ms <= 2.0)
    return Section((FIGURE,), (claim,))
