"""`groundstation identify LOG`: eq. (1)'s plant, axis by axis, from an excitation log.

LOG is what `groundstation experiment` flies (groundstation/identification/log.py). Per axis
of the log: the gain, time constant and dead time of eq. (1)'s structure (first order plus
dead time for x and y, times an integrator for altitude and yaw; `--structure` changes an
axis's), their 95 % intervals and the fit on held-out data (groundstation/identification/
fit.py), as a table or JSON (`--json`); `--out` writes the `[plant.*]` tables for `--config`,
`--png` the measured output against the model's.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from groundstation.commands.toml_file import toml_text, write_text
from groundstation.control.plant import AXES, Axis

if TYPE_CHECKING:
    from groundstation.identification.fit import AxisFit

STRUCTURES = {"first-order": False, "integrating": True}
EQ1_STRUCTURE: dict[Axis, bool] = {"x": False, "y": False, "altitude": True, "yaw": True}


def structure(text: str) -> tuple[Axis, bool]:
    """AXIS=KIND, e.g. altitude=first-order: (axis, integrating)."""
    axis, _, kind = text.partition("=")
    if axis not in AXES or kind not in STRUCTURES:
        raise argparse.ArgumentTypeError(
            f"expected AXIS=KIND with AXIS one of {', '.join(AXES)} and KIND one of "
            f"{', '.join(STRUCTURES)}, got {text!r}")
    return axis, STRUCTURES[kind]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, metavar="LOG",
                        help="an excitation log (JSON lines, as `groundstation experiment` "
                             "writes)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object keyed by axis instead of the table")
    parser.add_argument("--out", type=Path, metavar="FILE",
                        help="write the identified [plant.*] tables to FILE (for --config)")
    parser.add_argument("--png", type=Path, metavar="FILE",
                        help="draw each axis's measured output against the model's to FILE")
    parser.add_argument("--structure", type=structure, action="append", default=[],
                        metavar="AXIS=KIND",
                        help="fit AXIS as first-order or integrating (default: eq. (1)'s: x, "
                             "y first-order; altitude, yaw integrating); repeatable")


def run(args: argparse.Namespace) -> int:
    # Imported here: `groundstation --help` must not load scipy.
    from groundstation.identification.fit import fit_axis
    from groundstation.identification.log import read_excitation_log

    records = read_excitation_log(args.log)
    chosen = {**EQ1_STRUCTURE, **dict(args.structure)}
    fits = {axis: fit_axis(record, chosen[axis]) for axis, record in records.items()}
    if args.out is not None:
        write_text(args.out, plant_toml(fits, args.log), "--out")
        print(f"wrote {args.out}: [plant.*] of {', '.join(fits)}", file=sys.stderr)
    if args.png is not None:
        _draw(args.png, fits)
    if args.json:
        print(json.dumps({axis: json_object(f) for axis, f in fits.items()}, indent=2))
    else:
        print(_table(fits))
    return 0


def json_object(fit: AxisFit) -> dict[str, Any]:
    plant = fit.plant
    return {
        "gain": plant.gain,
        "time_constant_s": plant.time_constant_s,
        "delay_s": plant.delay_s,
        "integrating": plant.integrating,
        "fit_pct": fit.fit_pct if math.isfinite(fit.fit_pct) else None,  # a flat held-out part
        "gain_ci95": list(fit.gain_ci95),
        "time_constant_s_ci95": list(fit.time_constant_s_ci95),
        "delay_s_ci95": list(fit.delay_s_ci95),
        "samples": int(fit.record.t_s.size),
        "sample_period_s": fit.record.sample_period_s,
    }


def plant_toml(fits: dict[Axis, AxisFit], log: Path) -> str:
    tables = {f"plant.{axis}": {"gain": f.plant.gain, "time_constant_s": f.plant.time_constant_s,
                                "delay_s": f.plant.delay_s, "integrating": f.plant.integrating}
              for axis, f in fits.items()}
    return toml_text(f"The plant of eq. (1) identified from {log} by groundstation identify.\n"
                     f"Axes not listed keep their defaults.", tables)


def _interval(value: float, interval: tuple[float, float], digits: int) -> str:
    low, high = interval
    return f"{value:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def _table(fits: dict[Axis, AxisFit]) -> str:
    rows = [f"{'axis':<9}{'structure':<13}{'gain [95 %]':<26}{'tau [s] [95 %]':<26}"
            f"{'delay [s] [95 %]':<26}{'fit [%]':>8}"]
    for axis, f in fits.items():
        p = f.plant
        kind = "integrating" if p.integrating else "first-order"
        rows.append(f"{axis:<9}{kind:<13}{_interval(p.gain, f.gain_ci95, 3):<26}"
                    f"{_interval(p.time_constant_s, f.time_constant_s_ci95, 3):<26}"
                    f"{_interval(p.delay_s, f.delay_s_ci95, 3):<26}{f.fit_pct:>8.1f}")
    rows.append("fit: NRMSE on the held-out last 30 % of each axis's samples; intervals from "
                "the Jacobian (white noise)")
    return "\n".join(rows)


def _draw(file: Path, fits: dict[Axis, AxisFit]) -> None:
    """One row per axis: the measured output and the model's simulation, the held-out part
    shaded."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from groundstation.plots.excitation import OUTPUT_UNITS
    from groundstation.plots.room import save_figure

    fig = Figure(figsize=(12, 2.6 * len(fits)), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(fits), 1, squeeze=False)[:, 0]
    for ax, (axis, f) in zip(axes, fits.items(), strict=True):
        t = f.record.t_s - f.record.t_s[0]
        ax.plot(t, f.record.output, lw=0.8, label="measured")
        ax.plot(t, f.simulated, lw=1.0, label="model (simulated from the commands)")
        ax.axvspan(t[f.estimation_samples], t[-1], color="grey", alpha=0.15, label="held out")
        p = f.plant
        ax.set_title(f"{axis}: K {p.gain:.3g}, tau {p.time_constant_s:.3g} s, delay "
                     f"{p.delay_s:.3g} s{', integrating' if p.integrating else ''}; "
                     f"fit {f.fit_pct:.1f} %", fontsize=9)
        ax.set_ylabel(OUTPUT_UNITS[axis])
    axes[0].legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time from the axis's first sample [s]")
    save_figure(fig, file, dpi=100, format="png")
