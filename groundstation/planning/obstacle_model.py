"""The obstacle model of section IV: inflated boxes, point-obstacle decomposition, walls.

- Inflation: every obstacle and every wall is grown by the safety margin (Fig. 13's yellow
  box). The agent must stay outside these; collision checks use exact distances.
- Decomposition: "large obstacles are divided into several small obstacles" (sec. IV.B). The
  outline of each raw box, and the room's walls, are sampled at a spacing of at most
  `obstacle_spacing_m`, corners included, with the samples of each side placed symmetrically
  about its midpoint (equal intervals, no remainder left at one end). A symmetric map
  therefore gives a symmetric set of point obstacles (to the rounding of a coordinate), and
  the decomposition never breaks a symmetry by accident. The points lie on the raw outlines,
  so in free space every one is at least the safety margin away and the fields stay finite.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from groundstation.planning.geometry import (
    Array,
    BoxLike,
    RoomLike,
    box_distance,
    boxes_array,
    inflate,
    point_to_segment,
    room_array,
    segment_box_distance,
    segment_meets_box,
    wall_distance,
)


def symmetric_samples(centre: float, half_length: float, spacing_m: float) -> Array:
    """Points from centre - half_length to centre + half_length, both ends included, at equal
    spacing of at most `spacing_m`, placed in mirror pairs about `centre`."""
    intervals = max(1, int(np.ceil(2.0 * half_length / spacing_m - 1e-9)))
    # Integer numerators keep the offsets exact mirror images: (-k)/n == -(k/n).
    unit = (2.0 * np.arange(intervals + 1) - intervals) / intervals
    samples: Array = centre + half_length * unit
    return samples


def outline_points(box: Array, spacing_m: float) -> Array:
    """(P, 2) samples of the outline of box [x_min, y_min, x_max, y_max], corners once each."""
    cx, cy = (box[0] + box[2]) / 2.0, (box[1] + box[3]) / 2.0
    hx, hy = (box[2] - box[0]) / 2.0, (box[3] - box[1]) / 2.0
    xs = symmetric_samples(cx, hx, spacing_m)
    ys = symmetric_samples(cy, hy, spacing_m)[1:-1]  # the corners come with the x sides
    return np.concatenate(
        [
            np.column_stack([xs, np.full_like(xs, box[1])]),
            np.column_stack([xs, np.full_like(xs, box[3])]),
            np.column_stack([np.full_like(ys, box[0]), ys]),
            np.column_stack([np.full_like(ys, box[2]), ys]),
        ]
    )


def block_on_grid(free: npt.NDArray[np.bool_], xs: Array, ys: Array, boxes: Array,
                  margin_m: float, extra_m: float) -> None:
    """Clear `free[i, j]` at every node (xs[i], ys[j]) closer than `margin_m + extra_m` to a
    box. Each box only visits the nodes of its own window (those it can be within reach
    of), so the cost grows with the boxes' windows, not with the grid times the boxes. On a
    grid the distance to a box is separable: the gap along x depends on the column only, the
    gap along y on the row only (`geometry.box_distance`, without forming the nodes)."""
    reach_m = margin_m + extra_m
    if len(xs) == 0 or len(ys) == 0:
        return
    # A box out of reach of the whole grid (a small window of a big room) clears nothing:
    # every node's gap to it along one axis exceeds the reach (by more than rounding).
    slack_m = 1e-9
    boxes = boxes[(boxes[:, 0] - reach_m <= xs[-1] + slack_m)
                  & (boxes[:, 2] + reach_m >= xs[0] - slack_m)
                  & (boxes[:, 1] - reach_m <= ys[-1] + slack_m)
                  & (boxes[:, 3] + reach_m >= ys[0] - slack_m)]
    low = np.searchsorted(xs, boxes[:, 0] - reach_m) - 1
    high = np.searchsorted(xs, boxes[:, 2] + reach_m, side="right") + 1
    low_y = np.searchsorted(ys, boxes[:, 1] - reach_m) - 1
    high_y = np.searchsorted(ys, boxes[:, 3] + reach_m, side="right") + 1
    # Beyond each window (one node of slack against rounding) a node's gap along one axis
    # exceeds the reach on its own.
    windows = zip(boxes.tolist(), np.maximum(low, 0).tolist(), high.tolist(),
                  np.maximum(low_y, 0).tolist(), high_y.tolist(), strict=True)
    for box, i0, i1, j0, j1 in windows:
        x, y = xs[i0:i1], ys[j0:j1]
        gap_x = np.maximum(np.maximum(box[0] - x, x - box[2]), 0.0)
        gap_y = np.maximum(np.maximum(box[1] - y, y - box[3]), 0.0)
        distance = np.hypot(gap_x[:, None], gap_y[None, :])
        free[i0:i1, j0:j1] &= distance - margin_m - extra_m >= 0.0


@dataclass(frozen=True, eq=False)
class Workspace:
    """The room and the obstacles the agent knows of, as the planner sees them.

    `boxes` are the raw obstacles. The safety region of each obstacle and wall is every point
    closer to it than the margin: the box grown by the margin with corners rounded to the
    margin's radius, which is the exact configuration-space obstacle of a round drone of
    that radius (Fig. 13's yellow box, without the square corners it does not need). Free
    space is everything in the room outside them. `points` are the point obstacles of the
    decomposition (obstacle outlines and walls) that the potential fields act from.
    """

    room: Array
    boxes: Array
    margin_m: float
    spacing_m: float
    points: Array = field(init=False)

    def __post_init__(self) -> None:
        outlines = [outline_points(box, self.spacing_m) for box in (*self.boxes, self.room)]
        object.__setattr__(self, "points", np.concatenate(outlines))

    @classmethod
    def build(
        cls, room: RoomLike, obstacles: Sequence[BoxLike], margin_m: float, spacing_m: float
    ) -> Workspace:
        return cls(room_array(room), boxes_array(obstacles), margin_m, spacing_m)

    @cached_property
    def _point_index(self) -> tuple[tuple[int, cKDTree], ...]:
        """k-d trees over consecutive runs of `points`, each with the index of its first."""
        return ((0, cKDTree(self.points)),)

    def points_near(self, centre: Array, radius_m: float) -> Array:
        """The point obstacles within `radius_m` of `centre`, in the order of `points` (so
        the field sums them in the same order). k-d trees (`scipy.spatial.cKDTree`, built
        once per workspace, see `adding`) find them without visiting every point of a big
        room."""
        found = [first + np.asarray(tree.query_ball_point(centre, radius_m, return_sorted=True),
                                    dtype=np.intp)
                 for first, tree in self._point_index]
        near: Array = self.points[np.concatenate(found)]
        return near

    def around(self, centre: Array, radius_m: float) -> Workspace:
        """This workspace with only the boxes within `radius_m` of `centre`: the same
        collision answers for steps within the reach of those, and the same clearance where
        it is below what the boxes left out can offer (see `field_follower`)."""
        local = copy.copy(self)
        local.__dict__.pop("_point_index", None)
        if len(self.boxes):
            within = box_distance(centre[None, :], self.boxes)[0] <= radius_m
            object.__setattr__(local, "boxes", self.boxes[within])
        return local

    def clearance(self, points: Array, extra_m: float = 0.0) -> Array:
        """(K,) how far each point is from the safety regions grown by `extra_m`; negative
        inside. Free space is clearance >= 0. The clearance is 1-Lipschitz, which is what
        lets `step_collides` skip the exact test for most steps."""
        walls = wall_distance(points, self.room) - self.margin_m - extra_m
        if len(self.boxes) == 0:
            return walls
        boxes = box_distance(points, self.boxes).min(axis=1) - self.margin_m - extra_m
        result: Array = np.minimum(walls, boxes)
        return result

    def free_on_grid(self, xs: Array, ys: Array, extra_m: float) -> npt.NDArray[np.bool_]:
        """(len(xs), len(ys)): is clearance(extra_m) >= 0 at each node (xs[i], ys[j])? The
        same mask as `clearance` on every node, built box by box (`block_on_grid`), so the
        cost grows with the room's area plus the boxes' windows, not with their product. xs
        and ys must be increasing."""
        wall_x = np.minimum(xs - self.room[0], self.room[2] - xs)
        wall_y = np.minimum(ys - self.room[1], self.room[3] - ys)
        free: npt.NDArray[np.bool_] = (
            np.minimum(wall_x[:, None], wall_y[None, :]) - self.margin_m - extra_m >= 0.0)
        block_on_grid(free, xs, ys, self.boxes, self.margin_m, extra_m)
        return free

    def adding(self, boxes: Array) -> Workspace:
        """This workspace with `boxes` (N, 4) added: only their outlines are decomposed (a
        re-plan after a sensed obstacle reuses the rest)."""
        grown = copy.copy(self)
        grown.__dict__.pop("_point_index", None)
        object.__setattr__(grown, "boxes", np.concatenate([self.boxes, boxes]).reshape(-1, 4))
        outlines = [outline_points(box, self.spacing_m) for box in boxes]
        object.__setattr__(grown, "points", np.concatenate([self.points, *outlines]))
        trees = self.__dict__.get("_point_index")
        if trees is not None:
            # The first tree is kept; one tree over every point added since is built anew,
            # a re-plan's cost, until those points outnumber the first tree's.
            first, base = trees[0][0], trees[0][1]
            added_from = trees[1][0] if len(trees) > 1 else len(self.points)
            if len(grown.points) - added_from <= base.n:
                grown.__dict__["_point_index"] = (
                    (first, base), (added_from, cKDTree(grown.points[added_from:])))
        return grown

    def segments_clear(self, a: Array, b: Array, extra_m: float = 0.0) -> npt.NDArray[np.bool_]:
        """(S,) whether segment a[s]-b[s] stays in the free space shrunk by `extra_m`.

        The free room is convex, so both endpoints inside means the whole segment is. A
        safety region (a box grown by r with rounded corners) is the union of the box grown
        by r along x, the box grown by r along y, and discs of radius r at its corners. All
        three lie within the box grown by r along both axes, so only the (segment, box)
        pairs that meet that are tested exactly: in a big room a segment is near a few boxes,
        not all.
        """
        reach_m = self.margin_m + extra_m
        inner = inflate(self.room[None, :], -reach_m)[0]
        clear: npt.NDArray[np.bool_] = np.all(
            (a >= inner[:2]) & (a <= inner[2:]) & (b >= inner[:2]) & (b <= inner[2:]), axis=1
        )
        if len(self.boxes) == 0 or len(a) == 0:  # no segments: nothing to reduce over
            return clear
        low, high = np.minimum(a, b), np.maximum(a, b)
        reach = inflate(self.boxes, reach_m)
        # First the boxes near any of the segments at all, then the pairs.
        near = np.flatnonzero(np.all(reach[:, :2] <= high.max(axis=0), axis=1)
                              & np.all(reach[:, 2:] >= low.min(axis=0), axis=1))
        close = reach[near]
        s, m = np.nonzero((low[:, None, 0] <= close[:, 2]) & (high[:, None, 0] >= close[:, 0])
                          & (low[:, None, 1] <= close[:, 3]) & (high[:, None, 1] >= close[:, 1]))
        m = near[m]
        # A long diagonal segment's bounding box overlaps many boxes it passes far from: one
        # separating-axis test against the fully grown box drops those before the exact ones.
        passing = segment_meets_box(a[s], b[s], reach[m])
        s, m = s[passing], m[passing]
        boxes = self.boxes[m]
        in_rects = (
            segment_meets_box(a[s], b[s], boxes + np.array([-reach_m, 0.0, reach_m, 0.0]))
            | segment_meets_box(a[s], b[s], boxes + np.array([0.0, -reach_m, 0.0, reach_m])))
        corners = boxes[:, [0, 1, 2, 1, 2, 3, 0, 3]].reshape(-1, 4, 2)
        in_discs = (point_to_segment(corners, a[s, None, :], b[s, None, :]) < reach_m).any(axis=1)
        clear[s[in_rects | in_discs]] = False
        return clear

    def leaves_clear(self, a: Array, b: Array) -> bool:
        """Whether the straight flight a-b, from a point `a` inside the safety regions of
        some boxes (not of a wall), leaves them for free space: `b` is free, the segment is
        clear of every other region, and it starts away from each box whose region holds
        `a`. The distance to a box is convex along a line, so a segment that starts away
        from it never comes nearer."""
        if self.clearance(b[None, :])[0] < 0.0 or len(self.boxes) == 0:
            return False
        if wall_distance(a[None, :], self.room)[0] < self.margin_m:
            return False
        holding = box_distance(a[None, :], self.boxes)[0] < self.margin_m
        nearest = np.clip(a, self.boxes[holding, :2], self.boxes[holding, 2:])
        if not np.all((nearest - a) @ (a - b) > 0.0):  # not inside a box, going away from it
            return False
        others = copy.copy(self)
        others.__dict__.pop("_point_index", None)
        object.__setattr__(others, "boxes", self.boxes[~holding])
        return bool(others.segments_clear(a[None, :], b[None, :])[0])

    def step_collides(self, a: Array, b: Array, clearance_a: float, clearance_b: float) -> bool:
        """Whether the short step a-b enters a safety region, given both endpoint clearances.
        If they add up to more than the step's length no point between can be inside
        (1-Lipschitz clearance), so the exact test runs only near obstacles."""
        if clearance_a < 0.0 or clearance_b < 0.0:
            return True
        if clearance_a + clearance_b > float(np.hypot(*(b - a))):
            return False
        return not bool(self.segments_clear(a[None, :], b[None, :])[0])

    def raw_clearance(self, path: Array) -> float:
        """Least distance from the polyline `path` to any raw obstacle or wall. Along a
        segment the wall distance is concave, so its minimum is at a vertex."""
        walls = float(wall_distance(path, self.room).min())
        if len(self.boxes) == 0:
            return walls
        if len(path) == 1:
            return min(walls, float(box_distance(path, self.boxes).min()))
        boxes = float(segment_box_distance(path[:-1], path[1:], self.boxes).min())
        return min(walls, boxes)
