"""Eq. (1) against the emulator through the real link: a step on each axis, in real time.

`groundstation experiment`'s flight (the ordinary runtime, flight core and safety rules) with
its own short signals: the emulator in real time behind its MAVLink endpoint on 127.0.0.1,
the ground station's MAVLink adapter over real UDP; take off, hold the roomiest point, one
step per axis (x, y, altitude, yaw) on top of the gentle hold loop, land. The commands the
ground station sent, fed to the model of eq. (1) alone (zero-order hold from each tick's
time), predict the response; both are read at the telemetry samples' own times and their
63 % times measured alike. Altitude and yaw integrate: their response is the rate, the first
difference of the output between samples (for the model too, so both carry the same lag).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.control.plant import AXES, Axis, AxisPlant, DiscretePlant, PlantParams
from groundstation.paper.claims import Claim, Section
from groundstation.paper.figures import new_figure
from groundstation.paper.rooms import room_path
from groundstation.plots.room import save_figure

FIGURE = "eq1_emulator_link_steps.png"
FLIGHT_FOLDER = "eq1_link_flight"
ROOM = "fig14_room"
SEED = 17  # a fixed emulator seed (real time still varies a little from run to run)
# Per axis the step's normalized amplitude and length [s]: each at least twice its 63 %
# time, the velocity axes long enough to settle (1.15 s to 63 %), the whole flight short.
STEPS: dict[Axis, tuple[float, float]] = {"x": (0.03, 2.5), "y": (0.03, 2.5),
                                          "altitude": (0.3, 1.0), "yaw": (0.2, 0.6)}
SETTLE_S = 1.5  # hold before each step and after the last
# The hold loop's x and y gains, a quarter of `experiment`'s gentle ones: it pulls back on
# the drift a step makes, and the steps should stay steps (to 63 % of eq. (1)'s final value).
HOLD_SCALE = 0.25
HORIZONTAL: tuple[Axis, ...] = ("x", "y")
MODEL_DT_S = 0.001  # the model between ticks, so it can be read at any sample's time
SHOWN_BEFORE_S = 0.3
# The link's share: a tick's command crosses UDP and waits for the emulator's next physics
# step before it acts; on a loaded machine that can take up to about a control period. The
# telemetry's own age is taken out (samples are placed at their times), so what is left of
# the difference is that latency: one period (1/15 s) is the tolerance.
TOLERANCE_PERIODS = 1.0


def emulator_response(out: Path, plant_params: PlantParams) -> Section:
    """Fly the steps through the real link and draw them beside eq. (1) alone."""
    from groundstation.runtime.flight_log import read_flight_log  # with the flight: lazily

    summary, period_s, amplitudes = _fly(out / FLIGHT_FOLDER)
    records = list(read_flight_log(Path(summary["log"])))
    fig = new_figure(12, 3.4)
    differences_s, rows = [], []
    for ax, axis in zip(fig.subplots(1, len(AXES)), AXES, strict=True):
        plant = plant_params.axis(axis)
        onset_s, length_s = _window(records, axis)
        times, measured, predicted = _response(records, plant, axis)
        final = plant.gain * amplitudes[axis]  # where eq. (1) settles after the step alone
        t63_link, t63_model = (_time_to_63(times, values, onset_s, length_s, final)
                               for values in (measured, predicted))
        differences_s.append(abs(t63_link - t63_model))
        rows.append(f"{axis} {t63_link:.2f}/{t63_model:.2f} s")
        shown = (times >= onset_s - SHOWN_BEFORE_S) & (times <= onset_s + length_s + SETTLE_S)
        ax.plot(times[shown] - onset_s, measured[shown], ".-", label="emulator, real link")
        ax.plot(times[shown] - onset_s, predicted[shown], "--", label="eq. (1) alone")
        for t63, style in ((t63_link, "-"), (t63_model, "--")):
            ax.axvline(t63, color="grey", lw=0.8, ls=style)
        ax.axvspan(0.0, length_s, color="0.92", zorder=0)
        ax.set_title(f"{axis}: 63 % at {t63_link:.2f} s link, {t63_model:.2f} s model",
                     fontsize=9)
        ax.set_xlabel("time from the step [s]")
        ax.set_ylabel(_unit(axis, plant))
    fig.axes[0].legend(fontsize=8)
    save_figure(fig, out / FIGURE, dpi=100, format="png")
    tolerance_s = TOLERANCE_PERIODS * period_s
    worst_s = float(np.max(differences_s))  # NaN when a step has no 63 % time: fails
    flown = summary["outcome"] == "experiment_done"
    return Section((FIGURE,), (Claim(
        "eq1_emulator", "the emulator, stepped through the real MAVLink link, reaches 63 % "
        "when the plants of eq. (1) do", FIGURE,
        f"63 % times link/model {', '.join(rows)}: largest difference "
        f"{1e3 * worst_s:.0f} ms (tolerance {1e3 * tolerance_s:.0f} ms, one control period; "
        f"latency p99 {summary['latency_ms_p99']:.0f} ms)",
        flown and worst_s <= tolerance_s),))


def _fly(out: Path) -> tuple[dict[str, Any], float, dict[Axis, float]]:
    """`groundstation experiment`'s flight of `STEPS` over sim:// in real time; its summary,
    the control period and each step's amplitude."""
    from groundstation.commands.experiment import BODY_MARGIN_M, for_the_experiment
    from groundstation.commands.fly import fly_and_record
    from groundstation.flight.experiment import AxisSignal, Experiment
    from groundstation.identification.experiment import STEP_HOLD_S, hold_point, safe_amplitude
    from groundstation.runtime.setup import load_setup

    setup = load_setup(room_path(ROOM))
    # The generic vehicle takes the sticks (MANUAL_CONTROL) straight to its plant: an
    # autopilot personality would fly velocity setpoints through its own loops instead.
    sim = setup.scenario.tables.get("sim", {})
    tables = {**setup.scenario.tables, "sim": {
        **sim, "mavlink": {**sim.get("mavlink", {}), "autopilot": "generic"}}}
    setup = replace(setup, scenario=replace(setup.scenario, tables=tables))
    hold, clearance_m = hold_point(setup.scenario)
    room_m = clearance_m - setup.control.follower.body_radius_m - BODY_MARGIN_M
    period_s = setup.control.loop_period_s
    amplitudes: dict[Axis, float] = {}
    for axis, (amplitude, length_s) in STEPS.items():
        # safe_amplitude is for a step of STEP_HOLD_S: the drift grows with the length.
        limit = safe_amplitude(axis, setup.plant.axis(axis), room_m) * STEP_HOLD_S / length_s
        amplitudes[axis] = min(amplitude, limit)
    experiment = Experiment(hold, tuple(
        AxisSignal(axis, (amplitudes[axis],) * round(length_s / period_s))
        for axis, (_, length_s) in STEPS.items()), period_s, settle_s=SETTLE_S)
    setup = for_the_experiment(setup, hold)
    control = setup.control
    weaker = {f"pd_{axis}": replace(getattr(control, f"pd_{axis}"),
                                    gain=getattr(control, f"pd_{axis}").gain * HOLD_SCALE)
              for axis in HORIZONTAL}
    summary, _ = asyncio.run(fly_and_record(
        replace(setup, control=replace(control, **weaker)), "sim://", out, bus=None,
        fast=False, seed=SEED, status=None, experiment=experiment))
    return summary, period_s, amplitudes


def _window(records: Sequence[Mapping[str, Any]], axis: Axis) -> tuple[float, float]:
    """When `axis`'s step began and how long it lasted [s] (its `excitation` events)."""
    events = [r for r in records if r["kind"] == "event" and r["event"] == "excitation"
              and r["details"]["axis"] == axis]
    if len(events) != 2:
        return math.nan, math.nan  # the flight ended before: no 63 % time, the claim fails
    return events[0]["t_s"], events[1]["t_s"] - events[0]["t_s"]


def _response(records: Sequence[Mapping[str, Any]], plant: AxisPlant, axis: Axis
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The telemetry samples' times, the emulator's response and the model's, fed the
    commands sent (each from its tick's time on)."""
    from groundstation.identification.experiment import COMMAND_INDEX, OUTPUT_KEY

    ticks = [r for r in records if r["kind"] == "tick" and r["telemetry"] is not None
             and r["command"] is not None and r["phase"] == "follow"]
    samples: dict[float, float] = {}  # one entry per sample: a tick may read it again
    for tick in ticks:
        samples[round(tick["t_s"] - tick["telemetry"]["age_s"], 6)] = \
            tick["telemetry"][OUTPUT_KEY[axis]]
    times = np.array(sorted(samples))
    measured = np.array([samples[t] for t in times])
    model = DiscretePlant(plant, MODEL_DT_S)
    model.reset(float(measured[0]))
    grid = np.arange(times[0], times[-1] + MODEL_DT_S, MODEL_DT_S)
    tick_times = np.array([t["t_s"] for t in ticks])
    commands = np.array([t["command"][COMMAND_INDEX[axis]] for t in ticks])
    index = np.searchsorted(tick_times, grid, side="right") - 1  # the command in force
    trace = []
    for i in index:
        trace.append(model.output)
        model.step(commands[i] if i >= 0 else 0.0)
    predicted = np.interp(times, grid, trace)
    if plant.integrating:  # the rate, the same first difference on both
        if axis == "yaw":
            measured = np.unwrap(measured)
        mid = (times[1:] + times[:-1]) / 2
        return (mid, np.diff(measured) / np.diff(times), np.diff(predicted) / np.diff(times))
    return times, measured, predicted


def _time_to_63(times: np.ndarray, values: np.ndarray, onset_s: float, length_s: float,
                final: float) -> float:
    """From the step's onset to 63 % of the change `final` [s]; NaN if not within the step."""
    level = (1.0 - math.exp(-1.0)) * final
    inside = np.flatnonzero((times >= onset_s) & (times <= onset_s + length_s))
    base = float(np.interp(onset_s, times, values))
    reached = inside[(values[inside] - base) / final >= 1.0 - math.exp(-1.0)]
    if not len(reached) or reached[0] == 0:
        return math.nan
    k = int(reached[0])
    # Linear between the last sample below the level and the first at it.
    below, at = values[k - 1] - base, values[k] - base
    fraction = (level - below) / (at - below)
    t = float(times[k - 1] + fraction * (times[k] - times[k - 1]))
    return t - onset_s


def _unit(axis: Axis, plant: AxisPlant) -> str:
    if not plant.integrating:
        return f"v{axis} body [m/s]"
    return "climb rate [m/s]" if axis == "altitude" else "yaw rate [rad/s]"
