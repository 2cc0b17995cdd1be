"""The excitation an experiment flew (`groundstation experiment`): per axis, the command sent
and what the drone did, as `groundstation identify` will read them (identification/log.py)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from groundstation.control.plant import Axis
from groundstation.identification.log import AxisRecord
from groundstation.plots.room import save_figure

OUTPUT_UNITS: dict[Axis, str] = {"x": "forward velocity [m/s]", "y": "left velocity [m/s]",
                                 "altitude": "height [m]", "yaw": "heading [rad]"}


def draw_excitation(file: Path, records: Mapping[Axis, AxisRecord]) -> None:
    """One row per axis: the command (left scale) and the measured output (right scale)."""
    fig = Figure(figsize=(12, 2.4 * max(len(records), 1)), layout="constrained")
    FigureCanvasAgg(fig)
    rows = fig.subplots(max(len(records), 1), 1, squeeze=False)[:, 0]
    for ax, (axis, record) in zip(rows, records.items(), strict=False):
        t = record.t_s - record.t_s[0]
        ax.step(t, record.input, where="post", lw=0.8, color="tab:orange", label="command")
        ax.set_ylabel(f"{axis} command", color="tab:orange")
        out = ax.twinx()
        out.plot(t, record.output, lw=0.9, color="tab:blue", label="measured")
        out.set_ylabel(OUTPUT_UNITS[axis], color="tab:blue")
        ax.set_title(f"{axis}: {len(t)} samples every {1e3 * record.sample_period_s:.1f} ms",
                     fontsize=9)
    rows[-1].set_xlabel("time from the axis's first sample [s]")
    save_figure(fig, file, dpi=100, format="png")
