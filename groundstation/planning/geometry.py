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


def segment_meets_box(a: Array, b: Array, boxes: Array) -> npt.NDArray[np.bool_]:
    """Does segment a-b meet closed box `boxes`, elementwise over the broadcast leading axes
    (a, b (..., 2), boxes (..., 4))? Exact, by the separating axis theorem: they are apart
    iff the x extents, the y extents, or the projections on the segment's normal do not
    overlap (a zero-length segment is tested as a point)."""
    ax, ay, bx, by = a[..., 0], a[..., 1], b[..., 0], b[..., 1]
    x0, y0, x1, y1 = boxes[..., 0], boxes[..., 1], boxes[..., 2], boxes[..., 3]
    overlap_x = (np.maximum(ax, bx) >= x0) & (np.minimum(ax, bx) <= x1)
    overlap_y = (np.maximum(ay, by) >= y0) & (np.minimum(ay, by) <= y1)
    nx, ny = ay - by, bx - ax  # the segment's normal, unnormalized
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    hx, hy = (x1 - x0) / 2.0, (y1 - y0) / 2.0
    across = np.abs((cx - ax) * nx + (cy - ay) * ny) <= hx * np.abs(nx) + hy * np.abs(ny)
    meets: npt.NDArray[np.bool_] = overlap_x & overlap_y & across
    return meets


def segments_meet_boxes(a: Array, b: Array, boxes: Array) -> npt.NDArray[np.bool_]:
    """(S, M): does segment a[s]-b[s] meet closed box m? (`segment_meets_box`.)"""
    return segment_meets_box(a[:, None, :], b[:, None, :], boxes[None, :, :])


def point_to_segment(points: Array, a: Array, b: Array) -> Array:
    """Euclidean distance from point to segment a-b, elementwise over the broadcast leading
    axes (each (..., 2))."""
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    rx, ry = points[..., 0] - a[..., 0], points[..., 1] - a[..., 1]
    length_sq = dx * dx + dy * dy
    # A zero-length segment is its point a: any t in [0, 1] gives it.
    t = np.clip((rx * dx + ry * dy) / np.where(length_sq > 0, length_sq, 1.0), 0.0, 1.0)
    distance: Array = np.hypot(rx - t * dx, ry - t * dy)
    return distance


def point_segment_distance(points: Array, a: Array, b: Array) -> Array:
    """(K, S) Euclidean distance from each point to each segment a[s]-b[s]."""
    return point_to_segment(points[:, None, :], a[None, :, :], b[None, :, :])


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
