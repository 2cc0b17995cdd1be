"""Obstacles sensed in flight: range-sensor hits accumulated on a grid, merged into boxes.

The paper's virtual environment draws a sensed obstacle as a box and inflates it (Fig. 13);
here each range hit is placed in the room frame from the estimated pose, counted in a grid
cell, and a cell hit `min_hits` times becomes occupied (one stray reading does not make an
obstacle). Occupied cells are merged into axis-aligned boxes, row runs first and then equal
runs stacked vertically, so the planner sees a few rectangles, not hundreds of cells. Hits on
the walls or inside obstacles already known are ignored: those are in the map already.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.config import require


@dataclass(frozen=True, slots=True)
class ObstacleMapParams:
    cell_m: float = 0.1
    min_hits: int = 3
    wall_margin_m: float = 0.1  # hits this close to a wall are the wall

    def __post_init__(self) -> None:
        require(self.cell_m > 0, "cell_m", "must be positive")
        require(self.min_hits >= 1, "min_hits", "must be at least 1")
        require(self.wall_margin_m >= 0, "wall_margin_m", "must not be negative")


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned rectangle: lower-left corner and size, metres, room frame."""

    x_m: float
    y_m: float
    width_m: float
    depth_m: float

    def contains(self, x_m: float, y_m: float) -> bool:
        return (self.x_m <= x_m <= self.x_m + self.width_m
                and self.y_m <= y_m <= self.y_m + self.depth_m)


class ObstacleMap:
    """Accumulate range hits over a room; `boxes()` gives the sensed obstacles."""

    def __init__(self, room: Box, known: Sequence[Box], params: ObstacleMapParams | None = None,
                 ) -> None:
        self.params = params or ObstacleMapParams()
        self.room = room
        self.known = tuple(known)
        cell = self.params.cell_m
        self._shape = (math.ceil(room.width_m / cell), math.ceil(room.depth_m / cell))
        self._hits = np.zeros(self._shape, dtype=np.int32)
        self._occupied = np.zeros(self._shape, dtype=bool)
        self.ignored = 0  # hits on walls, known obstacles or non-finite

    def add_scan(self, x_m: float, y_m: float, yaw_rad: float,
                 hits: Iterable[tuple[float, float]]) -> bool:
        """Add (bearing_rad counter-clockwise from forward, distance_m) hits seen from a pose.

        Returns True when the set of occupied cells grew (a re-plan may be needed).
        """
        grew = False
        for bearing_rad, distance_m in hits:
            if not all(math.isfinite(v) for v in (x_m, y_m, yaw_rad, bearing_rad, distance_m)):
                self.ignored += 1
                continue
            hx = x_m + distance_m * math.cos(yaw_rad + bearing_rad)
            hy = y_m + distance_m * math.sin(yaw_rad + bearing_rad)
            if self._is_known(hx, hy):
                self.ignored += 1
                continue
            i = int((hx - self.room.x_m) / self.params.cell_m)
            j = int((hy - self.room.y_m) / self.params.cell_m)
            self._hits[i, j] += 1
            if not self._occupied[i, j] and self._hits[i, j] >= self.params.min_hits:
                self._occupied[i, j] = True
                grew = True
        return grew

    def boxes(self) -> list[Box]:
        """The occupied cells merged into rectangles."""
        cell = self.params.cell_m
        runs: dict[tuple[int, int], list[int]] = {}  # (i_start, i_end) -> rows j, in order
        for j in range(self._shape[1]):
            column = self._occupied[:, j]
            i = 0
            while i < self._shape[0]:
                if column[i]:
                    start = i
                    while i < self._shape[0] and column[i]:
                        i += 1
                    runs.setdefault((start, i), []).append(j)
                i += 1
        boxes = []
        for (i0, i1), rows in runs.items():
            # Split the rows of one run into stretches of consecutive j, one box each.
            breaks = [k for k in range(1, len(rows)) if rows[k] != rows[k - 1] + 1]
            for first, last in zip([0, *breaks], [*breaks, len(rows)], strict=True):
                j0, j1 = rows[first], rows[last - 1] + 1
                boxes.append(Box(self.room.x_m + i0 * cell, self.room.y_m + j0 * cell,
                                 (i1 - i0) * cell, (j1 - j0) * cell))
        return sorted(boxes, key=lambda b: (b.x_m, b.y_m))

    def _is_known(self, x_m: float, y_m: float) -> bool:
        margin = self.params.wall_margin_m
        r = self.room
        inside = (r.x_m + margin < x_m < r.x_m + r.width_m - margin
                  and r.y_m + margin < y_m < r.y_m + r.depth_m - margin)
        return not inside or any(box.contains(x_m, y_m) for box in self.known)
