"""Exact geometry of axis-aligned boxes, points and segments, vectorized with numpy.

Boxes are rows `[x_min, y_min, x_max, y_max]` of an (M, 4) array. Distances are Euclidean
and exact: from points (`box_distance`) and from segments (`segment_box_distance`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
Point = tuple[float, float]


class BoxLike(Protocol):
    """Anything with a lower-left corner and a size, metres, room frame."""

    @property
    def x_m(self) -> float: ...

    @property
    def y_m(self) -> float: ...

    @property
    def width_m(self) -> float: ...

    @property
    def depth_m(self) -> float: ...


class RoomLike(Protocol):
    """The walls: the room's extent in the room frame, metres."""

    @property
    def x_min_m(self) -> float: ...

    @property
    def x_max_m(self) -> float: ...

    @property
    def y_min_m(self) -> float: ...

    @property
    def y_max_m(self) -> float: ...


def boxes_array(boxes: Iterable[BoxLike]) -> Array:
    """(M, 4) rows [x_min, y_min, x_max, y_max] of boxes given by corner and size."""
    rows = [(b.x_m, b.y_m, b.x_m + b.width_m, b.y_m + b.depth_m) for b in boxes]
    return np.array(rows, dtype=float).reshape(-1, 4)


def room_array(room: RoomLike) -> Array:
    """(4,) [x_min, y_min, x_max, y_max] of the room."""
    return np.array([room.x_min_m, room.y_min_m, room.x_max_m, room.y_max_m], dtype=float)


def inflate(boxes: Array, margin_m: float) -> Array:
    """Grow every box by `margin_m` on each side (shrink, for a negative margin)."""
    grown: Array = boxes + np.array([-margin_m, -margin_m, margin_m, margin_m])
    return grown


def _axis_gaps(points: Array, boxes: Array) -> tuple[Array, Array]:
    """(K, M) gaps along x and along y from each point to each box (0 where within its span)."""
    px = points[:, 0:1]
    py = points[:, 1:2]
    gx = np.maximum(np.maximum(boxes[:, 0] - px, px - boxes[:, 2]), 0.0)
    gy = np.maximum(np.maximum(boxes[:, 1] - py, py - boxes[:, 3]), 0.0)
    return gx, gy


def box_distance(points: Array, boxes: Array) -> Array:
    """(K, M) Euclidean distance from each point to each closed box (0 inside)."""
    gx, gy = _axis_gaps(points, boxes)
    distance: Array = np.hypot(gx, gy)
    return distance


def segments_meet_boxes(a: Array, b: Array, boxes: Array) -> npt.NDArray[np.bool_]:
    """(S, M): does segment a[s]-b[s] meet closed box m? Exact, by the separating axis
    theorem: they are apart iff the x extents, the y extents, or the projections on the
    segment's normal do not overlap (a zero-length segment is tested as a point)."""
    ax, ay, bx, by = a[:, 0:1], a[:, 1:2], b[:, 0:1], b[:, 1:2]
    overlap_x = (np.maximum(ax, bx) >= boxes[:, 0]) & (np.minimum(ax, bx) <= boxes[:, 2])
    overlap_y = (np.maximum(ay, by) >= boxes[:, 1]) & (np.minimum(ay, by) <= boxes[:, 3])
    nx, ny = ay - by, bx - ax  # the segment's normal, unnormalized
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2.0, (boxes[:, 1] + boxes[:, 3]) / 2.0
    hx, hy = (boxes[:, 2] - boxes[:, 0]) / 2.0, (boxes[:, 3] - boxes[:, 1]) / 2.0
    across = np.abs((cx - ax) * nx + (cy - ay) * ny) <= hx * np.abs(nx) + hy * np.abs(ny)
    meets: npt.NDArray[np.bool_] = overlap_x & overlap_y & across
    return meets


def point_segment_distance(points: Array, a: Array, b: Array) -> Array:
    """(K, S) Euclidean distance from each point to each segment a[s]-b[s]."""
    d = b - a  # (S, 2)
    length_sq = np.einsum("sk,sk->s", d, d)
    rel = points[:, None, :] - a[None, :, :]  # (K, S, 2)
    # A zero-length segment is its point a: any t in [0, 1] gives it.
    t = np.clip(np.einsum("ksj,sj->ks", rel, d) / np.where(length_sq > 0, length_sq, 1.0),
                0.0, 1.0)
    diff = rel - t[:, :, None] * d[None, :, :]
    distance: Array = np.hypot(diff[..., 0], diff[..., 1])
    return distance


def segment_box_distance(a: Array, b: Array, boxes: Array) -> Array:
    """(S, M) exact Euclidean distance from each segment to each closed box.

    Zero when they meet; otherwise the closest pair involves an endpoint of the segment or a
    corner of the box, so the minimum over those four kinds of distance is exact.
    """
    meets = segments_meet_boxes(a, b, boxes)
    from_a = box_distance(a, boxes)
    from_b = box_distance(b, boxes)
    corners = boxes[:, [0, 1, 2, 1, 2, 3, 0, 3]].reshape(-1, 2)  # box m's at rows 4m..4m+3
    from_corners = point_segment_distance(corners, a, b).reshape(-1, 4, a.shape[0]).min(axis=1)
    distance: Array = np.where(meets, 0.0, np.minimum(np.minimum(from_a, from_b), from_corners.T))
    return distance


def wall_distance(points: Array, room: Array) -> Array:
    """(K,) distance from each point inside the room to its nearest wall (negative outside)."""
    x, y = points[:, 0], points[:, 1]
    distance: Array = np.minimum(np.minimum(x - room[0], room[2] - x),
                                 np.minimum(y - room[1], room[3] - y))
    return distance


def as_points(points: Sequence[Point] | Array) -> Array:
    """(K, 2) float array from a sequence of (x, y)."""
    return np.asarray(points, dtype=float).reshape(-1, 2)


def path_length_m(points: Array) -> float:
    """Length of the polyline through `points`."""
    if len(points) < 2:
        return 0.0
    steps = np.diff(points, axis=0)
    return float(np.hypot(steps[:, 0], steps[:, 1]).sum())
