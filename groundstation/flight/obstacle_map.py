"""Obstacles sensed in flight: range-sensor hits accumulated on a grid, merged into boxes.

The paper's virtual environment draws a sensed obstacle as a box and inflates it (Fig. 13);
here each range hit is placed in the room frame from the estimated pose, counted in a grid
cell, and a cell hit `min_hits` times becomes occupied (one stray reading does not make an
obstacle). Occupied cells are merged into axis-aligned boxes, row runs first and then equal
runs stacked vertically, so the planner sees a few rectangles, not hundreds of cells. A box
spans the hits its cells received, not the whole cells: a face seen at x = 2.8 m ends at
2.8 m, not at the cell's edge 10 cm further, which would close gaps the drone fits through
(a box is at least `min_thickness_m` thick, centred on its hits). Hits on
the walls or on obstacles already known (within `known_margin_m` of them, which absorbs the
range quantisation and the pose error) are ignored: those are in the map already.

A place can empty too. A cell whose every hit steady sweeps (`SeenClear`, as the range
tracks judge) saw through, `clear_sweeps` times with no hit in between, is cleared: an
object that left without being found moving (a cart pushed away, a person who stood, came
too close head-on, or walked off before the tracks could tell) leaves no box behind, which
would keep the drone from a free place or hold it inside a safety region that is not there.
Only the central `clear_share` of a sector judges: a sector reports its nearest ray, and a
place by a sector's edge, between its outer ray and the next sector, may be a face's end
that no ray met. Places up to `clear_edge_m` (a few sigmas of the range noise) short of the
range's end are judged: a drone held by an object stops with it near the end of its range.

Obstacles that move are not boxes: the other hits of each scan go to the range tracker
(`flight.range_tracks`), and a track found moving is a `MovingObstacle` (`moving`). Its hits
from then on stay out of the grid, and those it put there before it was found moving are
taken back out (a cell keeps the hits other objects gave it), so a person walking across the
room leaves no trail of boxes that would wall it off. Hits inside a peer vehicle's predicted
disc (grown by `peer_margin_m` and two of its sigmas) are that vehicle: neither grid nor track.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from groundstation.config import require
from groundstation.flight.moving import MovingObstacle
from groundstation.flight.range_tracks import RangeTracker, RangeTrackParams, SeenClear
from groundstation.planning.geometry import BoxLike, box_distance, boxes_array


@dataclass(frozen=True, slots=True)
class ObstacleMapParams:
    cell_m: float = 0.1
    min_hits: int = 3
    known_margin_m: float = 0.1  # hits this close to a wall or a known obstacle are it
    min_thickness_m: float = 0.02  # a box of hits on one face is at least this thick
    peer_margin_m: float = 0.1  # hits this close to a peer's predicted disc are the peer
    clear_sweeps: int = 3  # steady sweeps that see through a cell's hits, none hit, clear it
    clear_share: float = 0.67  # the central share of a sector that judges a place clear
    clear_edge_m: float = 0.05  # places this near the range's end are not judged clear
    tracks: RangeTrackParams = field(default_factory=RangeTrackParams)

    def __post_init__(self) -> None:
        require(self.cell_m > 0, "cell_m", "must be positive")
        require(self.min_thickness_m > 0, "min_thickness_m", "must be positive")
        require(self.min_hits >= 1, "min_hits", "must be at least 1")
        require(self.known_margin_m >= 0, "known_margin_m", "must not be negative")
        require(self.peer_margin_m >= 0, "peer_margin_m", "must not be negative")
        require(self.clear_sweeps >= 1, "clear_sweeps", "must be at least 1")
        require(0 < self.clear_share <= 1, "clear_share", "must be in (0, 1]")
        require(self.clear_edge_m >= 0, "clear_edge_m", "must not be negative")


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

    def __init__(self, room: Box, known: Sequence[BoxLike], params: ObstacleMapParams | None = None,
                 ) -> None:
        self.params = params or ObstacleMapParams()
        self.room = room
        self.known = tuple(known)
        self._known_boxes = boxes_array(self.known)
        cell = self.params.cell_m
        self._shape = (math.ceil(room.width_m / cell), math.ceil(room.depth_m / cell))
        self._hits = np.zeros(self._shape, dtype=np.int32)
        self._occupied = np.zeros(self._shape, dtype=bool)
        # The extent of the hits each cell received: lower (x, y) and upper (x, y).
        self._low = np.full((*self._shape, 2), np.inf)
        self._high = np.full((*self._shape, 2), -np.inf)
        # Steady sweeps that saw through every hit of the cell since it was last hit.
        self._seen_through = np.zeros(self._shape, dtype=np.int32)
        self.ignored = 0  # hits on walls, known obstacles or non-finite
        self.freed = 0  # occupied cells emptied: a track's, or seen through (room again)
        self.tracker = RangeTracker(self.params.tracks)
        # The grid hits each track gave before it was found moving, per cell: taken back out.
        self._given: dict[int, Counter[tuple[int, int]]] = {}

    def add_scan(self, x_m: float, y_m: float, yaw_rad: float,
                 hits: Iterable[tuple[float, float]], *, time_s: float,
                 moving: Sequence[MovingObstacle] = (), seen: SeenClear | None = None,
                 turn_radps: float = 0.0) -> bool:
        """Add (bearing_rad counter-clockwise from forward, distance_m) hits seen from a pose
        at time_s (the flight core's clock); `moving` are the peers, predicted to time_s;
        `seen` is the whole sweep (`SeenClear.of`), without which no track is found moving;
        `turn_radps`, how fast the drone turned then (a sweep turning faster than the
        tracks' `steady_turn_radps` is placed too loosely to tell what moves).

        Returns True when the set of occupied cells changed (a re-plan may be needed);
        `freed` counts the occupied cells emptied.
        """
        placed = []  # the hits in the room frame
        for bearing_rad, distance_m in hits:
            if not all(math.isfinite(v) for v in (x_m, y_m, yaw_rad, bearing_rad, distance_m)):
                self.ignored += 1
                continue
            placed.append((x_m + distance_m * math.cos(yaw_rad + bearing_rad),
                           y_m + distance_m * math.sin(yaw_rad + bearing_rad)))
        fresh = []
        for point, known in zip(placed, self._known(placed), strict=True):
            if known:
                self.ignored += 1
            elif not _on_peer(point, moving, time_s, self.params.peer_margin_m):
                fresh.append(point)
        steady = abs(turn_radps) <= self.params.tracks.steady_turn_radps
        labels, turned = self.tracker.update(np.array(fresh).reshape(-1, 2), time_s,
                                             (x_m, y_m, yaw_rad), seen if steady else None)
        changed = False
        hit_now = np.zeros(self._shape, dtype=bool)
        for (hx, hy), number in zip(fresh, labels, strict=True):
            if self.tracker.tracks[number].moving:
                continue
            i = int((hx - self.room.x_m) / self.params.cell_m)
            j = int((hy - self.room.y_m) / self.params.cell_m)
            self._given.setdefault(number, Counter())[(i, j)] += 1
            self._hits[i, j] += 1
            hit_now[i, j] = True
            self._low[i, j] = np.minimum(self._low[i, j], (hx, hy))
            self._high[i, j] = np.maximum(self._high[i, j], (hx, hy))
            if not self._occupied[i, j] and self._hits[i, j] >= self.params.min_hits:
                self._occupied[i, j] = True
                changed = True
        for number in turned:
            changed |= self._take_back(self._given.pop(number, Counter()))
        self._seen_through[hit_now] = 0
        if seen is not None and steady:
            changed |= self._clear_seen_through((x_m, y_m, yaw_rad), seen, ~hit_now)
        for number in set(self._given) - set(self.tracker.tracks):
            del self._given[number]  # a static object's track gone stale: its hits stay
        return changed

    def moving(self, now_s: float) -> tuple[MovingObstacle, ...]:
        """The range objects found moving and seen lately (`RangeTrackParams.stale_s`)."""
        return self.tracker.moving(now_s)

    def _take_back(self, given: Counter[tuple[int, int]]) -> bool:
        """Remove a moving track's hits from their cells; True when a cell was freed. A cell
        left with hits keeps the extent it had (the others' hits are not kept one by one)."""
        freed = False
        for (i, j), count in given.items():
            self._hits[i, j] -= count
            if self._hits[i, j] == 0:
                self._low[i, j], self._high[i, j] = np.inf, -np.inf
            if self._occupied[i, j] and self._hits[i, j] < self.params.min_hits:
                self._occupied[i, j] = False
                self.freed += 1
                freed = True
        return freed

    def _clear_seen_through(self, pose: tuple[float, float, float], seen: SeenClear,
                            judged: np.ndarray) -> bool:
        """Count the sweep against each `judged` cell with hits whose hits it saw through
        (all four corners of their extent), and clear the cells seen through
        `clear_sweeps` times; True when an occupied cell was cleared."""
        cells = np.argwhere((self._hits > 0) & judged)
        if len(cells) == 0:
            return False
        i, j = cells.T
        low, high = self._low[i, j], self._high[i, j]
        corners = np.stack([low, high, np.column_stack([low[:, 0], high[:, 1]]),
                            np.column_stack([high[:, 0], low[:, 1]])], axis=1)
        tracks = self.params.tracks
        through = seen.through(pose, corners.reshape(-1, 2), tracks.through_m,
                               self.params.clear_edge_m, self.params.clear_share)
        i, j = cells[through.reshape(-1, 4).all(axis=1)].T
        self._seen_through[i, j] += 1
        done = self._seen_through[i, j] >= self.params.clear_sweeps
        i, j = i[done], j[done]
        if len(i) == 0:
            return False
        freed = int(self._occupied[i, j].sum())
        self.freed += freed
        self._hits[i, j] = 0
        self._seen_through[i, j] = 0
        self._occupied[i, j] = False
        self._low[i, j], self._high[i, j] = np.inf, -np.inf
        for given in self._given.values():  # a track later found moving takes back the rest
            for cell in zip(i.tolist(), j.tolist(), strict=True):
                given.pop(cell, None)
        return freed > 0

    def boxes(self) -> list[Box]:
        """The occupied cells merged into rectangles spanning their hits."""
        runs: dict[tuple[int, int], list[int]] = {}  # (i_start, i_end) -> rows j, in order
        rim = np.zeros((1, self._shape[1]), dtype=np.int8)
        # +1 where a run of occupied cells starts along i, -1 one past where it ends.
        steps = np.diff(np.concatenate([rim, self._occupied.astype(np.int8), rim]), axis=0)
        for j in np.flatnonzero(self._occupied.any(axis=0)).tolist():
            starts, ends = np.flatnonzero(steps[:, j] > 0), np.flatnonzero(steps[:, j] < 0)
            for start, end in zip(starts.tolist(), ends.tolist(), strict=True):
                runs.setdefault((start, end), []).append(j)
        boxes = []
        for (i0, i1), rows in runs.items():
            # Split the rows of one run into stretches of consecutive j, one box each.
            breaks = [k for k in range(1, len(rows)) if rows[k] != rows[k - 1] + 1]
            for first, last in zip([0, *breaks], [*breaks, len(rows)], strict=True):
                j0, j1 = rows[first], rows[last - 1] + 1
                low = self._low[i0:i1, j0:j1].reshape(-1, 2).min(axis=0)
                high = self._high[i0:i1, j0:j1].reshape(-1, 2).max(axis=0)
                boxes.append(self._box(low, high))
        return sorted(boxes, key=lambda b: (b.x_m, b.y_m))

    def _box(self, low: np.ndarray, high: np.ndarray) -> Box:
        """The box from `low` to `high`, grown about its centre to the least thickness."""
        size = np.maximum(high - low, self.params.min_thickness_m)
        corner = (low + high) / 2 - size / 2
        return Box(float(corner[0]), float(corner[1]), float(size[0]), float(size[1]))

    def _known(self, points: Sequence[tuple[float, float]]) -> list[bool]:
        """Whether each point is on a wall or a known obstacle (within `known_margin_m`),
        the known obstacles' distances found for all the points of a scan in one go."""
        margin = self.params.known_margin_m
        r = self.room
        known = [not (r.x_m + margin < x_m < r.x_m + r.width_m - margin
                      and r.y_m + margin < y_m < r.y_m + r.depth_m - margin)
                 for x_m, y_m in points]
        if len(self._known_boxes) == 0 or all(known):
            return known
        near = box_distance(np.array(points).reshape(-1, 2), self._known_boxes).min(axis=1)
        return [k or bool(d <= margin) for k, d in zip(known, near.tolist(), strict=True)]


def _on_peer(point: tuple[float, float], peers: Sequence[MovingObstacle], time_s: float,
             margin_m: float) -> bool:
    """Whether `point` is inside a peer's disc predicted to time_s, grown by `margin_m` and
    two of the peer's sigmas."""
    for peer in peers:
        dt = time_s - peer.seen_s
        centre = (peer.x_m + peer.vx_mps * dt, peer.y_m + peer.vy_mps * dt)
        if math.dist(point, centre) <= peer.radius_m + 2 * peer.sigma_m + margin_m:
            return True
    return False
