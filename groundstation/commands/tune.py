"""`groundstation tune`: margins and step figures of each configured loop on the plant.

For x, y, altitude and yaw: the open-loop phase and gain margins and gain crossover of the
configured PD on the identified plant of eq. (1), and the rise time, overshoot and settling
time of the closed loop's step response (groundstation.control.tuning), as a table, as JSON
(`--json`) and as a Bode and step-response figure (`--png`). `--latency-ms` adds a measured
link latency (a flight's `latency_ms_p99`, frame capture to command sent) to every axis's
dead time: the loop the drone really flies.

`--design` goes the other way (the paper's FRTool workflow): for a target phase margin and
gain crossover it chooses K and T_d of eq. (8)'s form K (T_d s + 1) for each `--axis`
(default x and y) on the plant of `--config` (an identified `[plant.*]`, or eq. (1)), on the
sampled loop as built with its latency (`--view continuous`: FRTool's view, no hold, no
filter), prints the design against the configured gains and the table of the designed loops,
and writes `--out` FILE: the `[control]` loop rate, the `[control.pd_*]` tables and the
`[plant.*]` designed for, a file `--config` flies as it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path

import control
import numpy as np

from groundstation.cli_args import number_in
from groundstation.commands.toml_file import Table, toml_text, write_text
from groundstation.config import read_config
from groundstation.control.frequency_sweep import exact_delay_loop, sweep_grid
from groundstation.control.params import ControlParams, control_params_from, plant_params_from
from groundstation.control.pd import PdGains
from groundstation.control.plant import AXES, Axis, AxisPlant, PlantParams
from groundstation.control.sampled_loop import sampled_loop_response, sampled_step
from groundstation.control.tuning import (
    DesignView,
    LoopFigures,
    PdDesign,
    analyse,
    closed_loop_tf,
    design_pd,
    loop_delay_s,
    regulated_plant,
    step_times_s,
)
from groundstation.errors import InputError

JSON_KEYS = (
    "phase_margin_deg",
    "gain_margin",
    "gain_margin_db",
    "crossover_rad_s",
    "rise_time_s",
    "overshoot_pct",
    "settling_time_s",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="a TOML file whose [control] and [plant] tables override the defaults")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object keyed by axis instead of the table")
    parser.add_argument("--png", type=Path, metavar="FILE",
                        help="also draw the Bode plot and step response of every axis to FILE")
    parser.add_argument("--latency-ms", type=number_in(0.0, 1000.0), default=0.0, metavar="MS",
                        help="a measured link latency added to every axis's dead time (e.g. a "
                             "flight's latency_ms_p99)")
    design = parser.add_argument_group("design (--design)")
    design.add_argument("--design", action="store_true",
                        help="choose K and T_d of K (T_d s + 1) for a phase margin and crossover "
                             "instead of analysing the configured gains")
    design.add_argument("--axis", choices=AXES, action="append", default=[],
                        help="an axis to design (repeatable; default x and y)")
    design.add_argument("--phase-margin-deg", type=number_in(1.0, 89.0), metavar="DEG",
                        help=f"the target phase margin (default {DEFAULT_PHASE_MARGIN_DEG:g})")
    design.add_argument("--crossover-rad-s", type=number_in(0.01, 1000.0), metavar="RAD_S",
                        help=f"the target gain crossover (default {DEFAULT_CROSSOVER_RAD_S:g})")
    design.add_argument("--view", choices=("sampled", "continuous"), default=None,
                        help="the loop designed on: 'sampled', as built (default), or "
                             "'continuous', the paper's FRTool view (no hold, no filter)")
    design.add_argument("--out", type=Path, metavar="FILE",
                        help="write the designed [control] and the [plant] it is for to FILE")


# The targets whose design on eq. (1) is nearest the paper's C_x = 0.45 (1.64 s + 1) on the
# sampled loop: that controller flies PM 50.4 deg at 4.97 rad/s there (docs/control.md).
DEFAULT_PHASE_MARGIN_DEG = 50.0
DEFAULT_CROSSOVER_RAD_S = 5.0
_DESIGN_ONLY = ("axis", "phase_margin_deg", "crossover_rad_s", "view", "out")


def run(args: argparse.Namespace) -> int:
    if not args.design:
        given = [name for name in _DESIGN_ONLY if getattr(args, name) not in (None, [])]
        if given:
            raise InputError(f"--{given[0].replace('_', '-')}: only with --design")
    if args.png is not None:  # a path that cannot be written fails now, not after the work
        from groundstation.plots.room import check_figure_path

        check_figure_path(args.png)
    params, configured_plant = _load(args.config)
    plant_params = with_latency(configured_plant, args.latency_ms / 1000.0)
    if args.design:
        params = _design(args, params, configured_plant, plant_params)
    figures = analyse(params, plant_params)
    if args.png is not None:
        _draw(args.png, params, plant_params, figures)
    if args.json:
        objects = {axis: _json_object(f) for axis, f in figures.items()}
        if args.design:  # which gains the figures are of
            for axis, values in objects.items():
                pd = params.pd(axis)
                values.update(gain=pd.gain, derivative_time_s=pd.derivative_time_s,
                              designed=axis in (args.axis or ["x", "y"]))
        print(json.dumps(objects, indent=2))
    else:
        print(_table(params, figures))
    return 0


def _design(args: argparse.Namespace, params: ControlParams, configured_plant: PlantParams,
            plant_params: PlantParams) -> ControlParams:
    """The designed gains in `params`; the design printed (to stderr with --json) and
    written to --out."""
    margin = args.phase_margin_deg or DEFAULT_PHASE_MARGIN_DEG
    crossover = args.crossover_rad_s or DEFAULT_CROSSOVER_RAD_S
    view: DesignView = args.view or "sampled"
    designs: dict[Axis, PdDesign] = {}
    done: dict[tuple[AxisPlant, PdGains], PdDesign] = {}  # x and y are often the same loop
    for axis in dict.fromkeys(args.axis or ["x", "y"]):
        loop = (regulated_plant(axis, plant_params), params.pd(axis))
        try:
            if loop not in done:
                done[loop] = design_pd(*loop, margin, crossover, params.loop_period_s, view)
        except InputError as exc:
            raise InputError(f"--design, axis {axis}: {exc}") from None
        designs[axis] = done[loop]

    def gains(axis: Axis) -> PdGains:
        return designs[axis].gains if axis in designs else params.pd(axis)

    designed = dataclasses.replace(params, pd_x=gains("x"), pd_y=gains("y"),
                                   pd_altitude=gains("altitude"), pd_yaw=gains("yaw"))
    print(_design_table(params, designs, margin, crossover, view, args.latency_ms),
          file=sys.stderr if args.json else sys.stdout)
    if args.out is not None:
        write_text(args.out, _design_toml(designed, configured_plant, designs, margin,
                                          crossover, view, args.latency_ms), "--out")
        print(f"wrote {args.out}: [control.pd_*] of {', '.join(designs)} and [plant.*]",
              file=sys.stderr)
    return designed


def _design_table(params: ControlParams, designs: dict[Axis, PdDesign], margin: float,
                  crossover: float, view: DesignView, latency_ms: float) -> str:
    rows = [f"design: PM {margin:g} deg at {crossover:g} rad/s on the {view} loop "
            f"({params.loop_rate_hz:g} Hz, latency {latency_ms:g} ms)",
            f"{'axis':<9}{'K':>8}{'T_d [s]':>9}{'PM [deg]':>10}{'wc [rad/s]':>12}"
            f"{'GM [dB]':>9}   against the configured K (T_d s + 1)"]
    for axis, d in designs.items():
        old, new, m = params.pd(axis), d.gains, d.margins
        rows.append(
            f"{axis:<9}{new.gain:>8.4f}{new.derivative_time_s:>9.4f}{m.phase_margin_deg:>10.2f}"
            f"{m.crossover_rad_s:>12.3f}{m.gain_margin_db:>9.2f}   "
            f"{old.gain:g} ({old.derivative_time_s:g} s + 1): K {_change(new.gain, old.gain)}, "
            f"T_d {_change(new.derivative_time_s, old.derivative_time_s)}")
    return "\n".join(rows)


def _change(new: float, old: float) -> str:
    return f"{100.0 * (new / old - 1.0):+.1f} %" if old > 0 else f"{new:.4g} (was 0)"


def _design_toml(params: ControlParams, plant: PlantParams, designs: dict[Axis, PdDesign],
                 margin: float, crossover: float, view: DesignView, latency_ms: float) -> str:
    tables: dict[str, Table] = {"control": {"loop_rate_hz": params.loop_rate_hz}}
    for axis in designs:
        tables[f"control.pd_{axis}"] = _fields(params.pd(axis))
    for axis in AXES:
        tables[f"plant.{axis}"] = _fields(plant.axis(axis))
    return toml_text(f"groundstation tune --design: PM {margin:g} deg at {crossover:g} rad/s on "
                     f"the {view} loop,\nlatency {latency_ms:g} ms, for the [plant.*] below.",
                     tables)


def _fields(value: PdGains | AxisPlant) -> Table:
    return {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}


def _load(config: Path | None) -> tuple[ControlParams, PlantParams]:
    if config is None:
        return ControlParams(), PlantParams()
    doc = read_config(config)
    return control_params_from(doc, str(config)), plant_params_from(doc, str(config))


def with_latency(plant: PlantParams, latency_s: float) -> PlantParams:
    """Every axis with `latency_s` more dead time (the link's, on top of eq. (1)'s own)."""
    return PlantParams(**{axis: dataclasses.replace(plant.axis(axis),
                                                    delay_s=plant.axis(axis).delay_s + latency_s)
                          for axis in AXES})


def _json_object(figures: LoopFigures) -> dict[str, float | bool | None]:
    """The JSON keys of one axis; an infinite or undefined figure is null."""
    values = {key: float(getattr(figures, key)) for key in JSON_KEYS}
    return {key: v if math.isfinite(v) else None for key, v in values.items()}


def _table(params: ControlParams, figures: dict[Axis, LoopFigures]) -> str:
    header = (
        f"loop {params.loop_rate_hz:g} Hz; dead time = plant delay (+ --latency-ms) + T/2 "
        f"(zero-order hold); "
        f"Padé order {params.pade_order}\n"
        f"{'axis':<9}{'PM [deg]':>9}{'GM':>7}{'GM [dB]':>9}{'wc [rad/s]':>12}"
        f"{'rise [s]':>10}{'overshoot [%]':>15}{'settling [s]':>14}"
    )
    rows = [header]
    for axis, f in figures.items():
        rows.append(
            f"{axis:<9}{f.phase_margin_deg:>9.1f}{f.gain_margin:>7.2f}{f.gain_margin_db:>9.1f}"
            f"{f.crossover_rad_s:>12.2f}{f.rise_time_s:>10.2f}{f.overshoot_pct:>15.1f}"
            f"{f.settling_time_s:>14.2f}"
        )
    return "\n".join(rows)


def _draw(
    file: Path, params: ControlParams, plant_params: PlantParams, figures: dict[Axis, LoopFigures]
) -> None:
    """Per axis (one column): |L| and arg L with the exact delay and the sampled loop, and the
    closed-loop step response of the Padé model and of the discrete loop."""
    # Imported here: every `groundstation` command imports this module to list it.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from groundstation.plots.room import save_figure

    fig = Figure(figsize=(16, 10), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, len(AXES))
    dt = params.loop_period_s
    omega = sweep_grid(1e-2, 1e2, 2001)
    sampled_omega = omega[omega < math.pi / dt]
    for col, axis in enumerate(AXES):
        plant, gains, f = regulated_plant(axis, plant_params), params.pd(axis), figures[axis]
        delay = loop_delay_s(plant, dt)
        exact = exact_delay_loop(plant, gains, delay, omega)
        sampled = sampled_loop_response(plant, gains, dt, sampled_omega)
        mag, phase, step_ax = axes[0][col], axes[1][col], axes[2][col]
        mag.semilogx(omega, 20 * np.log10(np.abs(exact)), label="continuous, exact delay")
        mag.semilogx(sampled_omega, 20 * np.log10(np.abs(sampled)), "--", label="sampled loop")
        mag.axhline(0.0, color="grey", lw=0.8)
        mag.axvline(f.crossover_rad_s, color="grey", lw=0.8, ls=":")
        mag.set_title(
            f"{axis}: PM {f.phase_margin_deg:.1f} deg, GM {f.gain_margin_db:.1f} dB, "
            f"wc {f.crossover_rad_s:.2f} rad/s", fontsize=9,
        )
        phase.semilogx(omega, np.degrees(np.unwrap(np.angle(exact))))
        phase.semilogx(sampled_omega, np.degrees(np.unwrap(np.angle(sampled))), "--")
        phase.axhline(-180.0, color="grey", lw=0.8)
        phase.axvline(f.crossover_rad_s, color="grey", lw=0.8, ls=":")
        phase.set_ylim(-360, 0)
        closed = closed_loop_tf(plant, gains, delay, params.pade_order)
        times = step_times_s(closed)
        response = control.step_response(closed, times)
        step_ax.plot(response.time, np.squeeze(response.outputs), label="Padé model")
        step_times, step_output = sampled_step(plant, gains, dt, 0.01, float(times[-1]))
        step_ax.plot(step_times, step_output / 0.01, ".", ms=2, label="discrete loop")
        step_ax.set_title(
            f"rise {f.rise_time_s:.2f} s, overshoot {f.overshoot_pct:.1f} %, "
            f"settling {f.settling_time_s:.2f} s", fontsize=9,
        )
        step_ax.set_xlabel("time [s]")
        phase.set_xlabel("frequency [rad/s]")
    axes[0][0].set_ylabel("|L| [dB]")
    axes[1][0].set_ylabel("arg L [deg]")
    axes[2][0].set_ylabel("output / reference step")
    axes[0][0].legend(fontsize=8)
    axes[2][0].legend(fontsize=8)
    save_figure(fig, file, dpi=100, format="png")
