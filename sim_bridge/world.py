"""The room as the emulator knows it: walls and every obstacle, known or not.

Obstacles are the scenario's raw axis-aligned rectangles (lower-left corner plus size), taken
as floor-to-ceiling boxes. Two geometric queries serve the truth and the range sensor:

- `nearest_surface(x, y)`: the signed distance from a point to the nearest obstacle or wall
  (negative inside an obstacle or outside the room), and what that surface is;
- `ray_distance(x, y, bearing)`: how far a ray from a point travels before it meets an
  obstacle face (or, optionally, a wall), by the slab method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from groundstation.scenario import Scenario


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned rectangle in the room frame, metres."""

    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float

    def signed_distance_m(self, x_m: float, y_m: float) -> float:
        """Distance from the point to the rectangle; minus the depth when inside it."""
        dx = max(self.x_min_m - x_m, 0.0, x_m - self.x_max_m)
        dy = max(self.y_min_m - y_m, 0.0, y_m - self.y_max_m)
        if dx > 0.0 or dy > 0.0:
            return math.hypot(dx, dy)
        return -min(x_m - self.x_min_m, self.x_max_m - x_m, y_m - self.y_min_m, self.y_max_m - y_m)


WALL_NAMES = ("x_min", "x_max", "y_min", "y_max")  # the order of `wall_distances_m`


class World:
    """Walls and obstacles of one scenario."""

    def __init__(self, room: Box, obstacles: tuple[Box, ...], known: tuple[bool, ...]) -> None:
        if len(obstacles) != len(known):
            raise ValueError("one known flag per obstacle")
        self.room = room
        self.obstacles = obstacles
        self.known = known
        # The slabs of `ray_distances_m`: every box's and the room's x, then the same in y.
        xs = [*((b.x_min_m, b.x_max_m) for b in obstacles), (room.x_min_m, room.x_max_m)]
        ys = [*((b.y_min_m, b.y_max_m) for b in obstacles), (room.y_min_m, room.y_max_m)]
        self._slab_lo, self._slab_hi = np.array(xs + ys, dtype=float).T

    @classmethod
    def from_scenario(cls, scenario: Scenario) -> World:
        room = Box(
            scenario.room.x_min_m,
            scenario.room.y_min_m,
            scenario.room.x_max_m,
            scenario.room.y_max_m,
        )
        boxes = tuple(
            Box(o.x_m, o.y_m, o.x_m + o.width_m, o.y_m + o.depth_m) for o in scenario.obstacles
        )
        return cls(room, boxes, tuple(o.known for o in scenario.obstacles))

    def wall_distances_m(self, x_m: float, y_m: float) -> tuple[float, float, float, float]:
        """Signed distances to the walls x_min, x_max, y_min, y_max (negative: beyond it)."""
        r = self.room
        return (x_m - r.x_min_m, r.x_max_m - x_m, y_m - r.y_min_m, r.y_max_m - y_m)

    def ray_distances_m(
        self, x_m: float, y_m: float, bearings_rad: np.ndarray, *, walls: bool
    ) -> np.ndarray:
        """Distance along each ray (room bearings, radians) to the first face; inf for none.

        Slab method, all rays against all boxes and the room at once, both axes in one pass
        (columns: the boxes' x slabs, the room's, the boxes' y slabs, the room's). A ray
        starting inside an obstacle hits it at 0; so does every ray from outside the room when
        `walls` is set.
        """
        n = len(self.obstacles)
        dx, dy = np.cos(bearings_rad), np.sin(bearings_rad)
        origin = np.repeat((x_m, y_m), n + 1)
        direction = np.repeat(np.column_stack((dx, dy)), n + 1, axis=1)
        near, far = _slab(origin, direction, self._slab_lo, self._slab_hi)
        best = np.full(dx.shape, np.inf)
        if n:
            near_boxes = np.maximum(np.maximum(near[:, :n], near[:, n + 1 : 2 * n + 1]), 0.0)
            far_boxes = np.minimum(far[:, :n], far[:, n + 1 : 2 * n + 1])
            best = np.where(near_boxes <= far_boxes, near_boxes, np.inf).min(axis=1)
        if walls:
            r = self.room
            inside = r.x_min_m <= x_m <= r.x_max_m and r.y_min_m <= y_m <= r.y_max_m
            if not inside:
                return np.zeros(dx.shape)
            best = np.minimum(best, np.minimum(far[:, n], far[:, 2 * n + 1]))
        return best


def _slab(
    origin: np.ndarray, direction: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters (rays x slabs) of the slabs lo <= p <= hi, each slab
    (column) on its own axis: `origin`, `lo`, `hi` per slab, `direction` per ray and slab."""
    parallel = np.abs(direction) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo - origin) / direction
        t1 = (hi - origin) / direction
    inside = (lo <= origin) & (origin <= hi)
    near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    return near, far
