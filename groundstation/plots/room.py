"""The room figure, as in the paper's Figs. 6-10 and 14.

Walls as a bounding rectangle, known obstacles red, unknown ones black until sensed and
orange after, every safety region (the inflation of obstacles and walls) yellow, the designed path
black, flown paths blue and ground truth green, start and goal, re-plan points, and the
outcome in the title. `draw_room` draws onto any `Axes`; `room_figure` makes a stand-alone
figure on the Agg canvas, without pyplot (`figure.savefig(path, dpi=figure.dpi)` writes it).
"""

from __future__ import annotations

import errno
import os
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyBboxPatch, Rectangle

from groundstation.errors import InputError
from groundstation.planning.geometry import Point
from groundstation.scenario import Scenario

KNOWN_RGB = "#e00000"
UNKNOWN_RGB = "#000000"
SENSED_RGB = "#ff8c00"
SAFETY_RGB = "#ffe000"
WALL_RGB = "#404040"
START_RGB = "#00a000"
GOAL_RGB = "#c000c0"
REPLAN_RGB = "#7030a0"
TILE_RGB = "#c8c8c8"

PathKind = Literal["designed", "flown", "truth", "superseded"]
# colour, line width [pt], line style
_PATH_STYLE: dict[PathKind, tuple[str, float, str]] = {
    "designed": ("#000000", 2.0, "-"),
    "flown": ("#1f4fff", 1.6, "-"),
    "truth": ("#00b050", 1.6, "-"),
    "superseded": ("#808080", 1.2, "--"),
}
TILE_SPACING_M = 0.5  # ground-pattern spec: tile centres every 0.5 m from the origin


@dataclass(frozen=True)
class PathLayer:
    """A path to draw: designed (black), flown (blue), truth (green) or superseded (grey)."""

    points: Sequence[Point]
    kind: PathKind = "designed"
    label: str | None = None


def draw_room(
    ax: Axes,
    scenario: Scenario,
    *,
    sensed: Collection[int] = (),
    paths: Sequence[PathLayer] = (),
    replan_points: Sequence[Point] = (),
    title: str | None = None,
) -> None:
    """Draw `scenario` onto `ax`. `sensed` holds indices into `scenario.obstacles` of the
    unknown obstacles that were sensed (drawn orange instead of black)."""
    room = scenario.room
    margin = scenario.planner.safety_margin_m
    width_m, depth_m = room.x_max_m - room.x_min_m, room.y_max_m - room.y_min_m
    # The wall band: the whole room yellow, the free interior white over it.
    ax.add_patch(Rectangle((room.x_min_m, room.y_min_m), width_m, depth_m,
                           facecolor=SAFETY_RGB, edgecolor="none", zorder=0))
    if width_m > 2 * margin and depth_m > 2 * margin:
        ax.add_patch(Rectangle((room.x_min_m + margin, room.y_min_m + margin),
                               width_m - 2 * margin, depth_m - 2 * margin,
                               facecolor="white", edgecolor="none", zorder=0.5))
    _draw_tiles(ax, scenario)
    inside = Rectangle((room.x_min_m, room.y_min_m), width_m, depth_m, transform=ax.transData)
    for obstacle in scenario.obstacles:
        # Every point closer than the margin: the box grown by it, corners rounded to it.
        safety = FancyBboxPatch((obstacle.x_m, obstacle.y_m), obstacle.width_m,
                                obstacle.depth_m,
                                boxstyle=f"round,pad={margin},rounding_size={margin}",
                                facecolor=SAFETY_RGB, edgecolor="none", zorder=1)
        ax.add_patch(safety)
        safety.set_clip_path(inside)
    for i, obstacle in enumerate(scenario.obstacles):
        colour = KNOWN_RGB if obstacle.known else SENSED_RGB if i in sensed else UNKNOWN_RGB
        ax.add_patch(Rectangle((obstacle.x_m, obstacle.y_m), obstacle.width_m,
                               obstacle.depth_m, facecolor=colour, edgecolor="none", zorder=2))
    ax.add_patch(Rectangle((room.x_min_m, room.y_min_m), width_m, depth_m, fill=False,
                           edgecolor=WALL_RGB, linewidth=3.0, zorder=3))
    for layer in paths:
        if len(layer.points) > 1:
            xs, ys = zip(*layer.points, strict=True)
            colour, width, style = _PATH_STYLE[layer.kind]
            ax.plot(xs, ys, label=layer.label, color=colour, linewidth=width, linestyle=style,
                    zorder=4)
    if replan_points:
        xs, ys = zip(*replan_points, strict=True)
        ax.plot(xs, ys, linestyle="none", marker="X", markersize=10, color=REPLAN_RGB,
                label="re-plan", zorder=5)
    start, goal = scenario.mission.start, scenario.mission.goal
    ax.plot(*start, marker="o", markersize=10, color=START_RGB, linestyle="none",
            label="start", zorder=6)
    ax.plot(*goal, marker="*", markersize=16, color=GOAL_RGB, linestyle="none", label="goal",
            zorder=6)
    pad = 0.1
    ax.set_xlim(room.x_min_m - pad, room.x_max_m + pad)
    ax.set_ylim(room.y_min_m - pad, room.y_max_m + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else scenario.name)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=5, fontsize="small",
              frameon=False)


def _draw_tiles(ax: Axes, scenario: Scenario) -> None:
    """Faint dots at the floor's tile centres inside the room, for scale."""
    room = scenario.room
    first_i = int(-(-room.x_min_m // TILE_SPACING_M))
    first_j = int(-(-room.y_min_m // TILE_SPACING_M))
    xs = [i * TILE_SPACING_M for i in range(first_i, int(room.x_max_m // TILE_SPACING_M) + 1)]
    ys = [j * TILE_SPACING_M for j in range(first_j, int(room.y_max_m // TILE_SPACING_M) + 1)]
    grid = [(x, y) for x in xs for y in ys]
    if grid:
        gx, gy = zip(*grid, strict=True)
        ax.plot(gx, gy, linestyle="none", marker="s", markersize=3, color=TILE_RGB,
                zorder=0.8)


def room_figure(
    scenario: Scenario,
    *,
    size_px: tuple[int, int] = (800, 800),
    dpi: int = 100,
    sensed: Collection[int] = (),
    paths: Sequence[PathLayer] = (),
    replan_points: Sequence[Point] = (),
    title: str | None = None,
) -> Figure:
    """A stand-alone figure of `scenario` of `size_px` pixels (see `draw_room`)."""
    figure = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    draw_room(ax, scenario, sensed=sensed, paths=paths, replan_points=replan_points,
              title=title)
    figure.tight_layout()
    return figure


def save_figure(figure: Figure, path: str | Path, **options: Any) -> None:
    """`figure.savefig(path, ...)`; a file that cannot be written (a folder, a missing folder,
    a full disk) is an `InputError` naming it, and what was begun of it is removed."""
    try:
        figure.savefig(path, **options)
    except OSError as exc:
        begun = Path(path)
        if begun.is_file() and not begun.is_symlink():
            begun.unlink()
        raise _cannot_write(path, exc.strerror or str(exc)) from None


def check_figure_path(path: str | Path) -> None:
    """Refuse before any drawing what `save_figure` would refuse after it: a folder, or a
    file in a folder that does not exist."""
    target = Path(path)
    if target.is_dir():
        raise _cannot_write(path, os.strerror(errno.EISDIR))
    if not target.parent.is_dir():
        raise _cannot_write(path, os.strerror(errno.ENOENT))


def _cannot_write(path: str | Path, why: str) -> InputError:
    return InputError(f"{path}: cannot write the figure: {why}")
