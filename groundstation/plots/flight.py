"""The flight figure, like the paper's Fig. 14, drawn from a flight log's records.

On the room figure of `plots.room` (walls, known obstacles red, unknown ones black until
sensed and orange after, every safety region yellow): the designed path in black (each plan
up to where the next one took over; the abandoned rest of a plan grey, dashed), the flown
path as the ground station estimated it in blue, the emulator's true path in green when the
log has it, the re-plan points, and the obstacle boxes the range sensor found (orange
outlines: what the planner avoided). Things that move: each moving obstacle's true path
(brown, from the truth records' emulator times), with its box and the drone's true place
marked at the same moments every `MOMENT_S` seconds while it moves, so the encounter and the
detour read off the figure; and each peer or range track the planner avoided (the ticks'
`moving`), purple, dotted, with its last disc.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle, Rectangle

from groundstation.errors import InputError
from groundstation.flight.navigator import touched_unknown
from groundstation.flight.obstacle_map import Box
from groundstation.flight.tick_io import AIRBORNE
from groundstation.planning.geometry import Point
from groundstation.plots.room import SENSED_RGB, PathLayer, room_figure, save_figure
from groundstation.runtime.records import scenario_from_snapshot
from groundstation.scenario import MovingObstacle, Scenario

AIRBORNE_NAMES = frozenset(p.value for p in AIRBORNE)
MOVING_RGB = "#8b4513"
TRACK_RGB = "#9400d3"
MOMENT_S = 2.0  # a moving box and the drone are marked together this often


@dataclass(frozen=True)
class MovingLayers:
    """What moved in a flight, to draw: the true walks and the tracks."""

    # Per moving obstacle: its size and (t_s, x_m, y_m) centres at the truth records' times.
    walks: list[tuple[MovingObstacle, list[tuple[float, float, float]]]]
    drone: list[tuple[float, float, float]]  # (t_s, x_m, y_m): the drone's true path
    tracks: dict[str, list[tuple[float, float, float]]]  # key -> (x_m, y_m, radius_m)


def _point(xy: Sequence[float]) -> Point:
    return (float(xy[0]), float(xy[1]))


def _designed_layers(paths: Sequence[Sequence[Point]]) -> list[PathLayer]:
    """Each plan up to the vertex nearest the next plan's start (black); the rest grey."""
    layers: list[PathLayer] = []
    flown: list[Point] = []
    for i, path in enumerate(paths):
        if i + 1 < len(paths):
            start = np.array(paths[i + 1][0])
            cut = int(np.argmin(np.hypot(*(np.array(path) - start).T))) + 1
            flown.extend(path[:cut])
            layers.append(PathLayer(list(path[cut - 1:]), "superseded",
                                    "abandoned plan" if i == 0 else None))
        else:
            flown.extend(path)
    layers.append(PathLayer(flown, "designed", "designed path"))
    return layers


def flight_layers(records: Sequence[Mapping[str, Any]]) -> tuple[
        list[PathLayer], list[Point], list[Box]]:
    """The paths to draw, the re-plan points and the sensed boxes of a log."""
    paths = [[_point(p) for p in r["waypoints"]] for r in records if r["kind"] == "path"]
    replans = [_point(r["waypoints"][0]) for r in records
               if r["kind"] == "path" and r["reason"] == "replan"]
    flown = [(t["estimate"]["x_m"], t["estimate"]["y_m"]) for t in records
             if t["kind"] == "tick" and t.get("estimate") and t["phase"] in AIRBORNE_NAMES
             and t["estimate"]["x_m"] is not None and t["estimate"]["y_m"] is not None]
    truth = [(r["x_m"], r["y_m"]) for r in records if r["kind"] == "truth"]
    layers = _designed_layers(paths) if paths else []
    if truth:  # under the estimate, which covers it where the two agree
        layers.append(PathLayer(truth, "truth", "true path"))
    layers.append(PathLayer(flown, "flown", "flown (estimate)"))
    obstacles = [r for r in records if r["kind"] == "obstacles"]
    sensed = [Box(**b) for b in obstacles[-1]["sensed"]] if obstacles else []
    return layers, replans, sensed


def moving_layers(header: Mapping[str, Any], records: Sequence[Mapping[str, Any]],
                  ) -> MovingLayers:
    """The true walks of the header's moving obstacles (where the truth has emulator times)
    and the centres of every peer or track in the ticks' `moving`."""
    truth = [r for r in records if r["kind"] == "truth" and "sim_t_s" in r]
    walks = []
    for table in header["scenario"].get("moving_obstacles", []):
        moving = MovingObstacle(**{**table, "path": tuple(_point(p) for p in table["path"])})
        walks.append((moving, [(float(r["t_s"]), *moving.centre_at(float(r["sim_t_s"])))
                               for r in truth]))
    tracks: dict[str, list[tuple[float, float, float]]] = {}
    for tick in records:
        for seen in tick.get("moving", ()) if tick["kind"] == "tick" else ():
            tracks.setdefault(seen["key"], []).append((seen["x_m"], seen["y_m"],
                                                       seen["radius_m"]))
    drone = [(float(r["t_s"]), float(r["x_m"]), float(r["y_m"])) for r in truth]
    return MovingLayers(walks, drone, tracks)


def draw_moving(ax: Axes, layers: MovingLayers) -> None:
    """The true walks with the box and the drone at the same moments, and the tracks."""
    for n, (moving, walk) in enumerate(layers.walks):
        if len(walk) < 2:
            continue
        _, xs, ys = zip(*walk, strict=True)
        ax.plot(xs, ys, color=MOVING_RGB, linewidth=1.2, zorder=4.2,
                label="moving box (true)" if n == 0 else None)
        next_s = walk[0][0]
        for (t_s, x, y), previous in zip(walk[1:], walk, strict=False):
            if t_s < next_s or (x, y) == previous[1:]:
                continue  # marked lately, or standing
            next_s = t_s + MOMENT_S
            ax.add_patch(Rectangle((x - moving.width_m / 2, y - moving.depth_m / 2),
                                   moving.width_m, moving.depth_m, fill=False,
                                   edgecolor=MOVING_RGB, linewidth=0.8, zorder=4.2))
            ax.annotate(f"{t_s:.0f} s", (x, y), fontsize=7, color=MOVING_RGB, ha="center",
                        va="center", zorder=4.3)
            drone = min(layers.drone, key=lambda d: abs(d[0] - t_s))
            ax.plot(drone[1], drone[2], marker="o", markersize=4, color=MOVING_RGB,
                    linestyle="none", zorder=5.5)
            ax.annotate(f"{t_s:.0f} s", drone[1:], textcoords="offset points",
                        xytext=(4, 4), fontsize=7, color=MOVING_RGB, zorder=5.5)
    for n, (key, centres) in enumerate(sorted(layers.tracks.items())):
        xs, ys, _ = zip(*centres, strict=True)
        ax.plot(xs, ys, color=TRACK_RGB, linewidth=1.4, linestyle=":", zorder=4.4,
                label="tracked (moving)" if n == 0 else None)
        x, y, radius = centres[-1]
        ax.add_patch(Circle((x, y), radius, fill=False, edgecolor=TRACK_RGB, linewidth=1.0,
                            linestyle=":", zorder=4.4))
        ax.annotate(key, (x, y), textcoords="offset points", xytext=(0, -10), fontsize=7,
                    color=TRACK_RGB, ha="center", zorder=4.4)


def save_flight_png(path: str | Path, records: Sequence[Mapping[str, Any]], *,
                    size_px: tuple[int, int] = (800, 860), dpi: int = 100) -> None:
    """Write the flight figure of a log's `records` as a PNG."""
    header = next((r for r in records if r["kind"] == "header"), None)
    if header is None:
        raise InputError(f"{path}: the flight log has no header record")
    scenario: Scenario = scenario_from_snapshot(header["scenario"], str(path))
    end: Mapping[str, Any] = next((r for r in reversed(records) if r["kind"] == "end"), {})
    layers, replans, sensed = flight_layers(records)
    cell_m = float(header.get("runtime", {}).get("obstacle_map", {}).get("cell_m", 0.1))
    title = (f"{scenario.name}: {end.get('outcome') or 'interrupted'}, "
             f"{end.get('replans', 0)} re-plan(s)")
    figure = room_figure(scenario, size_px=size_px, dpi=dpi,
                         sensed=touched_unknown(scenario, sensed, cell_m), paths=layers,
                         replan_points=replans, title=title)
    ax = figure.axes[0]
    for box in sensed:
        ax.add_patch(Rectangle((box.x_m, box.y_m), box.width_m, box.depth_m, fill=False,
                               edgecolor=SENSED_RGB, linewidth=1.2, linestyle="--", zorder=4.5))
    moving = moving_layers(header, records)
    if moving.walks or moving.tracks:
        draw_moving(ax, moving)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=5, fontsize="small",
                  frameon=False)
    save_figure(figure, path, dpi=dpi, format="png")
