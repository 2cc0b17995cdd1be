"""The room as the emulator knows it: walls, every obstacle (known or not), the boxes that move
and the vehicles in it.

Obstacles are the scenario's raw axis-aligned rectangles (lower-left corner plus size), taken
as floor-to-ceiling boxes; a moving obstacle is such a box whose centre walks a polyline
(`moving_box`, a pure function of simulated time). Vehicles are discs of their radius that
each `SimDrone` places after every physics step; one is in the way only while it is airborne
(and solid). Two geometric queries serve the truth and the range sensor:

- `nearest_surface(x, y)`: the signed distance from a point to the nearest obstacle or wall
  (negative inside an obstacle or outside the room), and what that surface is;
- `ray_distance(x, y, bearing)`: how far a ray from a point travels before it meets an
  obstacle face, moving box, other vehicle (or, optionally, a wall), by the slab method.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from groundstation.scenario import MovingObstacle, Scenario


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


def moving_box(moving: MovingObstacle, t_s: float) -> Box:
    """Where the moving obstacle is at t_s (`MovingObstacle.centre_at`), as a box."""
    cx, cy = moving.centre_at(t_s)
    half_w, half_d = moving.width_m / 2, moving.depth_m / 2
    return Box(cx - half_w, cy - half_d, cx + half_w, cy + half_d)


@dataclass(frozen=True, slots=True)
class Disc:
    """A vehicle where it was last placed; `present`: airborne and solid, so in the way."""

    x_m: float
    y_m: float
    radius_m: float
    present: bool


class World:
    """Walls, obstacles and moving obstacles of one scenario, and the vehicles placed in it."""

    def __init__(
        self,
        room: Box,
        obstacles: tuple[Box, ...],
        known: tuple[bool, ...],
        moving: tuple[MovingObstacle, ...] = (),
    ) -> None:
        if len(obstacles) != len(known):
            raise ValueError("one known flag per obstacle")
        self.room = room
        self.obstacles = obstacles
        self.known = known
        self.moving = moving
        self.vehicles: dict[str, Disc] = {}
        # The slabs of `ray_distances_m`: every box's and the room's x, then the same in y.
        self._slab_lo, self._slab_hi, _ = self._slabs_with(())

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
        known = tuple(o.known for o in scenario.obstacles)
        return cls(room, boxes, known, scenario.moving_obstacles)

    def moving_boxes_at(self, t_s: float) -> tuple[Box, ...]:
        return tuple(moving_box(m, t_s) for m in self.moving)

    def place_vehicle(self, name: str, disc: Disc) -> None:
        self.vehicles[name] = disc

    def others(self, name: str) -> list[tuple[str, Disc]]:
        """The vehicles in `name`'s way now (present ones but itself)."""
        return [(n, d) for n, d in self.vehicles.items() if d.present and n != name]

    def wall_distances_m(self, x_m: float, y_m: float) -> tuple[float, float, float, float]:
        """Signed distances to the walls x_min, x_max, y_min, y_max (negative: beyond it)."""
        r = self.room
        return (x_m - r.x_min_m, r.x_max_m - x_m, y_m - r.y_min_m, r.y_max_m - y_m)

    def ray_distances_m(
        self,
        x_m: float,
        y_m: float,
        bearings_rad: np.ndarray,
        *,
        walls: bool,
        t_s: float = 0.0,
        viewer: str = "",
    ) -> np.ndarray:
        """Distance along each ray (room bearings, radians) to the first face; inf for none.

        Slab method, all rays against all boxes (fixed ones, then the moving ones where they
        are at t_s) and the room at once, both axes in one pass (columns: the boxes' x slabs,
        the room's, the boxes' y slabs, the room's); then every vehicle in `viewer`'s way as a
        disc. A ray starting inside an obstacle hits it at 0; so does every ray from outside
        the room when `walls` is set.
        """
        lo, hi, n = self._slab_lo, self._slab_hi, len(self.obstacles)
        if self.moving:
            lo, hi, n = self._slabs_with(self.moving_boxes_at(t_s))
        dx, dy = np.cos(bearings_rad), np.sin(bearings_rad)
        origin = np.repeat((x_m, y_m), n + 1)
        direction = np.repeat(np.column_stack((dx, dy)), n + 1, axis=1)
        near, far = _slab(origin, direction, lo, hi)
        best = np.full(dx.shape, np.inf)
        if n:
            near_boxes = np.maximum(np.maximum(near[:, :n], near[:, n + 1 : 2 * n + 1]), 0.0)
            far_boxes = np.minimum(far[:, :n], far[:, n + 1 : 2 * n + 1])
            best = np.where(near_boxes <= far_boxes, near_boxes, np.inf).min(axis=1)
        for _, disc in self.others(viewer):
            best = np.minimum(best, _disc_hits(x_m - disc.x_m, y_m - disc.y_m, dx, dy,
                                               disc.radius_m))
        if walls:
            r = self.room
            inside = r.x_min_m <= x_m <= r.x_max_m and r.y_min_m <= y_m <= r.y_max_m
            if not inside:
                return np.zeros(dx.shape)
            best = np.minimum(best, np.minimum(far[:, n], far[:, 2 * n + 1]))
        return best

    def _slabs_with(self, boxes: tuple[Box, ...]) -> tuple[np.ndarray, np.ndarray, int]:
        """The slab bounds of the fixed boxes followed by `boxes`, and the room's."""
        every = (*self.obstacles, *boxes)
        r = self.room
        xs = [*((b.x_min_m, b.x_max_m) for b in every), (r.x_min_m, r.x_max_m)]
        ys = [*((b.y_min_m, b.y_max_m) for b in every), (r.y_min_m, r.y_max_m)]
        lo, hi = np.array(xs + ys, dtype=float).T
        return lo, hi, len(every)


def _disc_hits(
    fx_m: float, fy_m: float, dx: np.ndarray, dy: np.ndarray, radius_m: float
) -> np.ndarray:
    """Ray parameter where each unit ray from (fx, fy), relative to a disc's centre, meets the
    disc: 0 from inside, inf for a miss or a disc behind."""
    c = fx_m * fx_m + fy_m * fy_m - radius_m * radius_m
    if c <= 0.0:
        return np.zeros(dx.shape)
    b = fx_m * dx + fy_m * dy
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    return np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)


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
