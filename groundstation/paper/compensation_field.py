"""Fig. 12: the compensation vector Tar of eq. (7) around a path, and lambda(L).

Tar is drawn on a grid around one segment of a designed path, each arrow scaled to unit
length (its direction is what eq. (7) decides); beside it lambda as a function of L.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from groundstation.control.compensation import CompensationParams, blend_weight, compensate
from groundstation.paper.claims import Claim, Section
from groundstation.paper.figures import new_figure
from groundstation.plots.room import save_figure

FIGURE = "fig12_compensation.png"
PREVIOUS_XY_M, NEXT_XY_M = (0.0, 0.0), (2.0, 0.0)


def compensation_field(out: Path, params: CompensationParams, grid_n: int) -> Section:
    fig = new_figure(11, 4)
    field_ax, weight_ax = fig.subplots(1, 2, width_ratios=(2, 1))
    xs, ys = np.linspace(-0.2, 1.8, grid_n), np.linspace(-0.8, 0.8, grid_n)
    px, py, tx, ty = [], [], [], []
    for x in xs:
        for y in ys:
            tar = compensate((x, y), PREVIOUS_XY_M, NEXT_XY_M, params).target_xy_m
            norm = float(np.hypot(*tar)) or 1.0
            px.append(x)
            py.append(y)
            tx.append(tar[0] / norm)
            ty.append(tar[1] / norm)
    field_ax.quiver(px, py, tx, ty, angles="xy", color="#1f4fff", width=0.003)
    field_ax.plot(*zip(PREVIOUS_XY_M, NEXT_XY_M, strict=True), "k-", lw=2, label="path")
    for side in (-1, 1):
        field_ax.axhline(side * params.threshold_m, color="grey", ls=":", lw=0.8)
    field_ax.plot(*NEXT_XY_M, "k>", ms=10, label="next waypoint")
    field_ax.set_aspect("equal")
    field_ax.set_title(f"Tar (unit length), L0 = {params.threshold_m} m, n = "
                       f"{params.exponent:g}", fontsize=9)
    field_ax.set_xlabel("x [m]")
    field_ax.set_ylabel("y [m]")
    field_ax.legend(fontsize=8, loc="lower left")
    errors_m = np.linspace(0.0, 1.5 * params.threshold_m, 301)
    weight_ax.plot(errors_m, [blend_weight(e, params) for e in errors_m])
    weight_ax.set_xlabel("path error L [m]")
    weight_ax.set_ylabel("lambda")
    weight_ax.set_title("lambda = 1 - (L / L0)^n below L0, 0 above", fontsize=9)
    save_figure(fig, out / FIGURE, dpi=100, format="png")
    half = blend_weight(params.threshold_m / 2, params)
    beyond = blend_weight(params.threshold_m, params)
    return Section((FIGURE,), (Claim(
        "fig12_lambda", "Tar barely changes near the path and turns straight back to it "
        "far from it", FIGURE, f"lambda(L0/2) = {half:.4f}, lambda(L0) = {beyond:g}",
        half > 0.9 and beyond == 0.0),))
