"""Figs. 13 and 14: a mission flown in the emulator by `groundstation fly --fast` (lockstep).

Fig. 14 is `fly`'s own flight plot (designed path black, the ground station's estimate blue,
the emulator's truth green) and its summary's path-error statistics. Fig. 13 is the room as
the ground station saw it at the end: known obstacles red, each box the range sensor found
brown, and that box enlarged by the safety margin (yellow outline), the region the planner
avoided.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path
from typing import Any

from matplotlib.patches import Rectangle

from groundstation.paper.claims import Claim, Section
from groundstation.paper.rooms import load_room, room_path
from groundstation.paper.subcommand import run_json
from groundstation.plots.flight import flight_layers
from groundstation.plots.room import PathLayer, room_figure, save_figure
from groundstation.runtime.flight_log import read_flight_log

FIG13, FIG14 = "fig13_known_sensed_inflated.png", "fig14_flown_mission.png"
ROOM = "fig14_room"
SEED = 14  # a fixed emulator seed: the same flight on every run
DEVIATION_LIMIT_M = 0.5  # L0: beyond it the compensation turns fully back to the path
SENSED_BOX_RGB, INFLATED_RGB = "#8b4513", "#d4a000"  # the paper's brown and yellow boxes


def flown_mission(out: Path) -> tuple[list[Section], dict[str, Any]]:
    """Fig. 13's and Fig. 14's sections, and `fly`'s summary."""
    flight_dir = out / "fig14_flight"
    summary: dict[str, Any] = run_json(
        "fly", "--fast", "--no-zenoh", "--json", "--seed", str(SEED),
        "--scenario", str(room_path(ROOM)), "--out", str(flight_dir))
    shutil.copyfile(summary["plot"], out / FIG14)
    sensed = _draw_sensed(out / FIG13, Path(summary["log"]))
    worst = summary["true_path_error_max_m"]
    fig13 = Section((FIG13,), (Claim(
        "fig13_sensed_inflated", "a detected obstacle is shown and enlarged into a safety "
        "area", FIG13, f"{sensed} box(es) sensed in flight, each drawn with its margin",
        sensed > 0),))
    fig14 = Section((FIG14,), (
        Claim("fig14_reached", "the drone detects and avoids the obstacles and reaches the "
              "goal", FIG14, f"{summary['outcome']}, {summary['replans']} re-plan(s), "
              f"{summary['collisions']} collision(s)",
              summary["reached"] and summary["collisions"] == 0),
        Claim("fig14_deviation", "few deviations from the designed path, acceptable "
              "overshoot at sharp bends", FIG14,
              f"true path error RMS {summary['true_path_error_rms_m']:.3f} m, max "
              f"{worst:.3f} m (limit L0 = {DEVIATION_LIMIT_M} m)",
              worst is not None and worst < DEVIATION_LIMIT_M),
    ))
    return [fig13, fig14], summary


def _draw_sensed(file: Path, log: Path) -> int:
    """Draw Fig. 13 from the flight log; the number of sensed boxes."""
    scenario = load_room(ROOM)
    # What the ground station knew: the known obstacles and what it sensed, not the truth.
    known_only = dataclasses.replace(scenario, obstacles=scenario.known_obstacles)
    layers, _, boxes = flight_layers(list(read_flight_log(log)))
    margin = scenario.planner.safety_margin_m
    flown = [layer for layer in layers if layer.kind == "flown"]
    figure = room_figure(known_only, paths=[PathLayer(p.points, "flown", "flown")
                                            for p in flown],
                         title="known (red), sensed (brown), enlarged (yellow)")
    ax = figure.axes[0]
    for box in boxes:
        ax.add_patch(Rectangle((box.x_m - margin, box.y_m - margin), box.width_m + 2 * margin,
                               box.depth_m + 2 * margin, fill=False, edgecolor=INFLATED_RGB,
                               linewidth=2.0, zorder=4.4))
        ax.add_patch(Rectangle((box.x_m, box.y_m), box.width_m, box.depth_m,
                               facecolor=SENSED_BOX_RGB, edgecolor="none", zorder=4.5))
    save_figure(figure, file, dpi=100, format="png")
    return len(boxes)
