"""Geometry of a waypoint path as a polyline parametrised by arc length s (metres).

Consecutive duplicate waypoints are merged, so every segment has a positive length and a
direction. A one-point path has length 0 and no direction.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from groundstation.control.compensation import foot_on_segment


@dataclass(frozen=True, slots=True)
class Projection:
    """The nearest point of the path to a position."""

    arc_m: float
    foot_xy: np.ndarray
    distance_m: float
    segment: int


class Polyline:
    """The path between its waypoints, with arc length, direction and nearest-point queries."""

    def __init__(self, waypoints: Sequence[tuple[float, float]]) -> None:
        points = np.asarray(waypoints, dtype=float).reshape(-1, 2)
        keep = np.ones(len(points), dtype=bool)
        keep[1:] = np.any(np.abs(np.diff(points, axis=0)) > 1e-12, axis=1)
        self.vertices: np.ndarray = points[keep]
        self.waypoint_indices: np.ndarray = np.flatnonzero(keep)
        """The index in `waypoints` of each vertex (duplicates merged into the first)."""
        chords = np.diff(self.vertices, axis=0)
        self.segment_lengths_m: np.ndarray = np.hypot(chords[:, 0], chords[:, 1])
        self.arc_m: np.ndarray = np.concatenate([[0.0], np.cumsum(self.segment_lengths_m)])
        self.directions: np.ndarray = chords / np.maximum(self.segment_lengths_m, 1e-300)[:, None]
        # The same numbers as Python floats: a tick's queries touch a few segments, and
        # numpy's per-call overhead on two-element arrays is most of their cost.
        self._arcs: list[float] = self.arc_m.tolist()
        self._vertices_xy: list[tuple[float, float]] = [(x, y) for x, y in self.vertices.tolist()]
        self._directions_xy: list[tuple[float, float]] = [
            (x, y) for x, y in self.directions.tolist()]
        self._length_m: float = self._arcs[-1]
        self._segments = len(self.segment_lengths_m)
        # `_xy_at` of each vertex's arc length, as the inner segments of `project` need it.
        self._at_vertices_xy = [self._xy_at(a) for a in self._arcs]

    @property
    def length_m(self) -> float:
        return self._length_m

    @property
    def segment_count(self) -> int:
        return self._segments

    @property
    def goal_xy(self) -> np.ndarray:
        goal: np.ndarray = self.vertices[-1]
        return goal

    def segment_at(self, arc_m: float) -> int:
        """The segment holding arc length `arc_m` (a vertex belongs to the segment it starts)."""
        if self._segments == 0:
            return 0
        index = bisect.bisect_right(self._arcs, arc_m) - 1
        return min(max(index, 0), self._segments - 1)

    def point_at(self, arc_m: float) -> np.ndarray:
        """The point at arc length `arc_m`, clamped to the path."""
        return np.array(self._xy_at(arc_m))

    def points_at(self, arcs_m: np.ndarray) -> np.ndarray:
        """`point_at` of each of `arcs_m` (N x 2)."""
        arcs = np.asarray(arcs_m, dtype=float).reshape(-1)
        if self._segments == 0:
            return np.repeat(self.vertices[:1], len(arcs), axis=0)
        s = np.minimum(np.maximum(arcs, 0.0), self._length_m)
        i = np.clip(np.searchsorted(self.arc_m, s, side="right") - 1, 0, self._segments - 1)
        points: np.ndarray = self.vertices[i] + (s - self.arc_m[i])[:, None] * self.directions[i]
        return points

    def _xy_at(self, arc_m: float) -> tuple[float, float]:
        if self._segments == 0:
            return self._vertices_xy[0]
        s = min(max(arc_m, 0.0), self._length_m)
        i = self.segment_at(s)
        (x, y), (dx, dy), along = self._vertices_xy[i], self._directions_xy[i], s - self._arcs[i]
        return x + along * dx, y + along * dy

    def direction_at(self, arc_m: float) -> np.ndarray:
        """The unit tangent at `arc_m` (that of the last segment at the goal); zero if none."""
        if self.segment_count == 0:
            return np.zeros(2)
        direction: np.ndarray = self.directions[self.segment_at(arc_m)].copy()
        return direction

    def project(self, point_xy: np.ndarray, arc_from_m: float, arc_to_m: float) -> Projection:
        """The nearest point of the path to `point_xy` among arc lengths [arc_from, arc_to]."""
        if self._segments == 0:
            foot = self.vertices[0].copy()
            return Projection(0.0, foot, float(np.hypot(*(point_xy - foot))), 0)
        lo = min(max(arc_from_m, 0.0), self._length_m)
        hi = min(max(arc_to_m, lo), self._length_m)
        px, py = float(point_xy[0]), float(point_xy[1])
        first = self.segment_at(lo)
        candidates = []  # (arc, foot) on each segment of the window
        arcs, at_vertices = self._arcs, self._at_vertices_xy
        for i in range(first, self.segment_at(hi) + 1):
            arc_lo, arc_hi = max(lo, arcs[i]), min(hi, arcs[i + 1])
            start = at_vertices[i] if arc_lo == arcs[i] else self._xy_at(arc_lo)
            end = at_vertices[i + 1] if arc_hi == arcs[i + 1] else self._xy_at(arc_hi)
            fx, fy, fraction = foot_on_segment(px, py, start, end)
            candidates.append((arc_lo + fraction * (arc_hi - arc_lo), fx, fy))
        # One numpy hypot over the window: it rounds unlike math.hypot, and the distances
        # (and which segment is nearest) are those the follower was tuned and tested with.
        _, feet_x, feet_y = zip(*candidates, strict=True)
        distances = np.hypot(px - np.array(feet_x), py - np.array(feet_y))
        best = int(np.argmin(distances))  # the first of equals, as a strict < scan
        arc, fx, fy = candidates[best]
        return Projection(arc, np.array((fx, fy)), float(distances[best]), first + best)

    def project_earliest(self, point_xy: np.ndarray, slack_m: float) -> Projection:
        """The nearest point on the earliest segment that comes within `slack_m` of the
        nearest distance: where a path that passes the same place twice (a closed loop)
        should be joined when the drone's progress is not known yet."""
        if self.segment_count == 0:
            return self.project(point_xy, 0.0, 0.0)
        gaps = self._segment_gaps(np.asarray(point_xy, dtype=float).reshape(1, 2))
        first = int(np.flatnonzero(gaps[0] <= gaps[0].min() + slack_m)[0])
        return self.project(point_xy, float(self.arc_m[first]), float(self.arc_m[first + 1]))

    def distances_m(self, points_xy: np.ndarray) -> np.ndarray:
        """Distance from each of `points_xy` (N x 2) to the whole path (the path error)."""
        pts = np.asarray(points_xy, dtype=float).reshape(-1, 2)
        if self.segment_count == 0:
            d0: np.ndarray = np.hypot(*(pts - self.vertices[0]).T)
            return d0
        gaps = self._segment_gaps(pts)
        nearest: np.ndarray = gaps.min(axis=1)
        return nearest

    def _segment_gaps(self, pts: np.ndarray) -> np.ndarray:
        """The distance from each point (rows) to each segment (columns)."""
        starts = self.vertices[:-1]
        rel = pts[:, None, :] - starts[None, :, :]
        along = np.einsum("nsk,sk->ns", rel, self.directions)
        along = np.clip(along, 0.0, self.segment_lengths_m[None, :])
        feet = starts[None, :, :] + along[:, :, None] * self.directions[None, :, :]
        gaps: np.ndarray = np.hypot(*(pts[:, None, :] - feet).transpose(2, 0, 1))
        return gaps
