"""Eq. (1) against the emulator behind the link: the Fig. 14 flight's commands, replayed.

Each control tick of the flight log holds the command sent and the telemetry received. Fed
the same commands at the same 15 Hz (zero-order hold), the model of eq. (1) alone predicts
the body velocity the emulator reported back through the (lockstep) link; the figure puts
the two side by side, and the residual measures how far the emulator is from eq. (1).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.control.plant import Axis, DiscretePlant, PlantParams
from groundstation.paper.claims import Claim, Section
from groundstation.paper.figures import new_figure
from groundstation.plots.room import save_figure
from groundstation.runtime.flight_log import read_flight_log

FIGURE = "eq1_emulator_replay.png"
# axis, index of its command in a tick's command, the telemetry it drives
CHANNELS: tuple[tuple[Axis, int, str], ...] = (("x", 0, "vx_body_mps"), ("y", 1, "vy_body_mps"))
RESIDUAL_LIMIT = 0.02  # of the largest speed flown: the emulator is eq. (1) up to noise


def emulator_response(out: Path, log: Path, plant_params: PlantParams) -> Section:
    records = list(read_flight_log(log))
    tick_rate_hz = float(next(r for r in records if r["kind"] == "header")["tick_rate_hz"])
    ticks = [r for r in records if r["kind"] == "tick" and r["phase"] == "follow"]
    fig = new_figure(12, 3.4)
    worst = 0.0
    for ax, (axis, index, key) in zip(fig.subplots(1, len(CHANNELS)), CHANNELS, strict=True):
        times, measured, predicted = _replay(ticks, plant_params, axis, index, key,
                                             tick_rate_hz)
        relative = float(np.sqrt(np.mean((predicted - measured) ** 2))
                         / max(np.abs(measured).max(), 1e-9))
        worst = max(worst, relative)
        ax.plot(times, measured, label="emulator, through the link")
        ax.plot(times, predicted, "--", label="eq. (1) alone, same commands")
        ax.set_title(f"{axis}: residual RMS {100 * relative:.2f} % of the peak", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{key} [m/s]")
        ax.legend(fontsize=8)
    save_figure(fig, out / FIGURE, dpi=100, format="png")
    return Section((FIGURE,), (Claim(
        "eq1_emulator", "the emulator answers through the link as the plants of eq. (1)",
        FIGURE, f"residual RMS at most {100 * worst:.2f} % of the peak speed",
        worst < RESIDUAL_LIMIT),))


def _replay(ticks: Sequence[Mapping[str, Any]], plant_params: PlantParams, axis: Axis,
            index: int, key: str, tick_rate_hz: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ticks' times, the measured values and the model's prediction for them."""
    model = DiscretePlant(plant_params.axis(axis), 1.0 / tick_rate_hz)
    model.reset(ticks[0]["telemetry"][key])
    predicted = []
    for tick in ticks:
        predicted.append(model.output)  # what the tick reads: before its own command acts
        command = tick["command"]  # none before the first follow tick's: hover
        model.step(command[index] if command else 0.0)
    times = np.array([t["t_s"] for t in ticks])
    measured = np.array([t["telemetry"][key] for t in ticks])
    return times, measured, np.array(predicted)
