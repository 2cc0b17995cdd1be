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
        self._boxes = np.array(
            [(b.x_min_m, b.y_min_m, b.x_max_m, b.y_max_m) for b in obstacles], dtype=float
        ).reshape(-1, 4)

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

        Slab method, all rays against all boxes at once. A ray starting inside an obstacle
        hits it at 0; so does every ray from outside the room when `walls` is set.
        """
        dx, dy = np.cos(bearings_rad), np.sin(bearings_rad)
        best = np.full(dx.shape, np.inf)
        if self._boxes.size:
            near_x, far_x = _slab(x_m, dx, self._boxes[:, 0], self._boxes[:, 2])
            near_y, far_y = _slab(y_m, dy, self._boxes[:, 1], self._boxes[:, 3])
            near = np.maximum(np.maximum(near_x, near_y), 0.0)
            far = np.minimum(far_x, far_y)
            best = np.where(near <= far, near, np.inf).min(axis=1)
        if walls:
            r = self.room
            inside = r.x_min_m <= x_m <= r.x_max_m and r.y_min_m <= y_m <= r.y_max_m
            if not inside:
                return np.zeros(dx.shape)
            _, exit_x = _slab(x_m, dx, np.array([r.x_min_m]), np.array([r.x_max_m]))
            _, exit_y = _slab(y_m, dy, np.array([r.y_min_m]), np.array([r.y_max_m]))
            best = np.minimum(best, np.minimum(exit_x, exit_y)[:, 0])
        return best


def _slab(
    origin: float, direction: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ray parameters (rays x boxes) of the slabs lo <= p <= hi on one axis."""
    d = direction[:, None]
    parallel = np.abs(d) < 1e-12
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo[None, :] - origin) / d
        t1 = (hi[None, :] - origin) / d
    inside = (lo[None, :] <= origin) & (origin <= hi[None, :])
    near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
    far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
    return near, far
