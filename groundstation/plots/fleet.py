"""Several vehicles in one room: each one's true track in its own colour over the room figure
(`groundstation fly --fast` on a `[[vehicles]]` scenario writes it as fleet.png).

Each track starts at a circle (its start) and ends at a cross (its goal); dots mark every
`MARK_EVERY_S` of flight, the same times on every track, so where two vehicles were at the
same moment can be read off; the moment of their least separation is joined by a dashed line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import combinations
from pathlib import Path

from groundstation.plots.room import room_figure, save_figure
from groundstation.scenario import Scenario

MARK_EVERY_S = 2.0
COLOURS = ("#1f4fff", "#e07000", "#00a060", "#c000c0", "#008080", "#806000", "#ff2060",
           "#404040", "#60a000", "#0080ff")

Track = Sequence[tuple[float, float, float]]  # (t_s, x_m, y_m) on the one clock


def closest_approach(tracks: Mapping[str, Track]) -> tuple[str, str, int, int] | None:
    """The two vehicles and the sample indices of their least separation at one time (the
    tracks are sampled on one clock: equal times are matched)."""
    best: tuple[float, tuple[str, str, int, int]] | None = None
    for a, b in combinations(tracks, 2):
        at_b = {round(t, 6): k for k, (t, _, _) in enumerate(tracks[b])}
        for i, (t, x, y) in enumerate(tracks[a]):
            j = at_b.get(round(t, 6))
            if j is not None:
                d = math.hypot(x - tracks[b][j][1], y - tracks[b][j][2])
                if best is None or d < best[0]:
                    best = (d, (a, b, i, j))
    return None if best is None else best[1]


def save_fleet_png(path: str | Path, scenario: Scenario, tracks: Mapping[str, Track], *,
                   title: str) -> None:
    figure = room_figure(scenario, title=title)
    ax = figure.axes[0]
    for (name, track), colour in zip(tracks.items(), COLOURS * len(tracks), strict=False):
        if not track:
            continue
        xs, ys = [p[1] for p in track], [p[2] for p in track]
        ax.plot(xs, ys, color=colour, linewidth=1.6, label=name, zorder=3)
        ax.plot(xs[0], ys[0], marker="o", color=colour, markersize=7, zorder=4)
        ax.plot(xs[-1], ys[-1], marker="x", color=colour, markersize=9, zorder=4)
        # The first sample of each MARK_EVERY_S on the clock: the same moments on every track.
        marks = [p for p, before in zip(track[1:], track, strict=False)
                 if math.floor(p[0] / MARK_EVERY_S) != math.floor(before[0] / MARK_EVERY_S)]
        ax.plot([p[1] for p in marks], [p[2] for p in marks], linestyle="none", marker=".",
                color=colour, markersize=5, zorder=4)
    closest = closest_approach(tracks)
    if closest is not None:
        a, b, i, j = closest
        pa, pb = tracks[a][i], tracks[b][j]
        ax.plot([pa[1], pb[1]], [pa[2], pb[2]], linestyle="--", color="#000000", linewidth=1.0,
                zorder=5, label=f"closest: {math.hypot(pa[1] - pb[1], pa[2] - pb[2]):.2f} m")
    ax.legend(loc="upper left", fontsize=8)
    save_figure(figure, path, dpi=figure.dpi)
