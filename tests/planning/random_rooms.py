"""Seeded random square rooms for the planning scale bench and the same-answers test.

Issue 18's rooms: boxes of 0.3-0.8 m a side, at least 0.7 m apart (and from start and goal),
20 % of them unknown, start and goal 0.5 m from opposite corners. The obstacle count grows
with the area, as in the issue's table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.scenario import Obstacle, Room

# Side of the room [m] -> obstacle count (issue 18's table; 3.5 m is the shipped rooms' 3-5).
OBSTACLES_PER_SIDE_M = {3.5: 4, 7.0: 11, 14.0: 50, 28.0: 200, 56.0: 800}
SENSING_RANGE_M = 1.0  # the shipped scenarios' range
_GAP_M = 0.7
_CORNER_M = 0.5


@dataclass(frozen=True)
class RandomRoom:
    room: Room
    known: tuple[Obstacle, ...]
    unknown: tuple[Obstacle, ...]
    start: tuple[float, float]
    goal: tuple[float, float]


def _gap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from box a [x0, y0, x1, y1] to each box of b (N, 4)."""
    gx = np.maximum(np.maximum(b[:, 0] - a[2], a[0] - b[:, 2]), 0.0)
    gy = np.maximum(np.maximum(b[:, 1] - a[3], a[1] - b[:, 3]), 0.0)
    result: np.ndarray = np.hypot(gx, gy)
    return result


def random_room(side_m: float, seed: int, count: int | None = None) -> RandomRoom:
    """A room of `side_m` with `count` boxes (the table's by default), seeded."""
    rng = np.random.default_rng(seed)
    wanted = OBSTACLES_PER_SIDE_M[side_m] if count is None else count
    start, goal = (_CORNER_M, _CORNER_M), (side_m - _CORNER_M, side_m - _CORNER_M)
    # Start and goal as zero-size boxes, so the same gap test keeps boxes away from them.
    placed = [np.array([*start, *start]), np.array([*goal, *goal])]
    for _ in range(200 * wanted):
        if len(placed) - 2 == wanted:
            break
        width, depth = rng.uniform(0.3, 0.8, size=2)
        x, y = rng.uniform(0.0, side_m - width), rng.uniform(0.0, side_m - depth)
        box = np.array([x, y, x + width, y + depth])
        if _gap(box, np.array(placed)).min() >= _GAP_M:
            placed.append(box)
    boxes = placed[2:]
    unknown = set(rng.choice(len(boxes), size=round(0.2 * len(boxes)), replace=False).tolist())
    obstacles = [Obstacle(float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1]),
                          known=k not in unknown) for k, b in enumerate(boxes)]
    return RandomRoom(Room(0.0, side_m, 0.0, side_m),
                      tuple(o for o in obstacles if o.known),
                      tuple(o for o in obstacles if not o.known), start, goal)
