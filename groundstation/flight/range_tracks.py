"""Range objects that move: each scan's hits clustered, clusters associated with tracks, a
constant-velocity Kalman filter per track.

A scan's hits (room frame, walls and known obstacles already left out) that lie closer than
`cluster_gap_m` to each other are one object; its measurement is their centroid. A cluster
joins the track whose prediction to the scan's time is nearest, within `gate_m` plus three
sigmas of that prediction (nearest pairs first, one cluster per track); a cluster that joins
none starts a track. The filter's state is (x, y, vx, vy), driven by white-noise acceleration
(`accel_sigma_mps2`: a person starts, stops and turns).

A track is found moving once it has been updated `min_updates` times, its speed is above
`moving_speed_mps` and `moving_sigmas` sigmas of the filter's speed, its filtered centre has
travelled `moving_travel_m` from where it was born, and the sensor has seen through
`min_seen_through` of the places it was hit at (`SeenClear`: a sector saw nothing there, or
something more than `through_m` beyond): a later sweep did (it left), or a sweep of the last
`recall_s` did (it came). Speed alone cannot tell: the part of a long static face within
range slides along it as the drone flies past, at the drone's speed; what a static face
cannot do is leave or come. Only a cluster's inner hits on a face met at least `steep_deg`
from its surface count as places: a sector reports its nearest ray at its centre's bearing,
so a hit on a face met at a grazing angle is placed in front of the face, and a cluster's end
may be a corner that another sweep's rays pass beside; both would be seen through. Only
sweeps taken while the drone turns slower than `steady_turn_radps` judge (`update`'s view):
a sweep is placed with the estimated heading of its instant, and while the drone turns at
3 rad/s a few milliseconds of error put a static face's hits where the next sweep sees
through them. Once moving, a track stays so until it goes stale: not updated for
`stale_s`, it is dropped.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from groundstation.config import require
from groundstation.flight.moving import MovingObstacle
from groundstation.types import RangeReading


@dataclass(frozen=True, slots=True)
class RangeTrackParams:
    cluster_gap_m: float = 0.2  # hits of one scan closer than this are one object
    gate_m: float = 0.25  # a cluster joins a track predicted within this (+ 3 sigma)
    hit_sigma_m: float = 0.05  # 1-sigma of a cluster's centroid (partly seen faces)
    accel_sigma_mps2: float = 0.3  # the walking model's white-noise acceleration
    initial_speed_sigma_mps: float = 1.0  # a new track's velocity is unknown up to this
    moving_speed_mps: float = 0.1  # moving: faster than this ...
    moving_sigmas: float = 2.5  # ... and than this many sigmas of the speed estimate ...
    moving_travel_m: float = 0.25  # ... having travelled this far since the track was born
    min_updates: int = 5  # ... after this many scans ...
    min_seen_through: int = 3  # ... and seen through this many of the places it was hit at
    through_m: float = 0.15  # a hit this much beyond a place sees through it
    range_edge_m: float = 0.1  # places this near the range's end are not judged (noise)
    recall_s: float = 3.0  # places hit, and sweeps, are looked back at for this long
    steep_deg: float = 30.0  # only hits on a face met at least this steeply are places
    stale_s: float = 2.0  # a track not seen for this long is dropped
    min_radius_m: float = 0.1  # a moving obstacle's disc is at least this large
    steady_turn_radps: float = 0.5  # sweeps taken turning faster than this do not judge

    def __post_init__(self) -> None:
        for key in ("cluster_gap_m", "gate_m", "hit_sigma_m", "accel_sigma_mps2",
                    "initial_speed_sigma_mps", "moving_speed_mps", "moving_sigmas",
                    "moving_travel_m", "stale_s", "min_radius_m", "through_m", "recall_s",
                    "range_edge_m", "steep_deg", "steady_turn_radps"):
            require(getattr(self, key) > 0, key, "must be positive")
        require(self.min_updates >= 1, "min_updates", "must be at least 1")
        require(self.min_seen_through >= 1, "min_seen_through", "must be at least 1")


@dataclass(frozen=True, slots=True)
class SeenClear:
    """What one sweep saw: every sector's bearing (counter-clockwise from forward) and its
    distance, `math.inf` for a sector that saw nothing out to `max_range_m`."""

    bearings_rad: np.ndarray
    distances_m: np.ndarray
    sector_width_rad: float
    max_range_m: float

    @classmethod
    def of(cls, sweep: RangeReading) -> SeenClear:
        bearings = (*sweep.bearings_rad, *sweep.clear_bearings_rad)
        distances = (*sweep.distances_m, *[math.inf] * len(sweep.clear_bearings_rad))
        return cls(np.array(bearings, dtype=float), np.array(distances, dtype=float),
                   sweep.sector_width_rad, sweep.max_range_m)

    def through(self, pose: tuple[float, float, float], points: np.ndarray,
                beyond_m: float, edge_m: float, inner_share: float = 1.0) -> np.ndarray:
        """(N,) whether the sweep from `pose` saw through each room point: the sector it
        lies in saw nothing, or something more than `beyond_m` further (points out of the
        field of view or within `edge_m` of the range's end: not seen). With `inner_share`
        below 1, only that central share of each sector's width judges."""
        through: np.ndarray = seen_through([(pose, self)], points, beyond_m, edge_m,
                                           inner_share)[0]
        return through


def seen_through(views: Sequence[tuple[tuple[float, float, float], SeenClear]],
                 points: np.ndarray, beyond_m: float, edge_m: float,
                 inner_share: float = 1.0) -> np.ndarray:
    """(V, N): `SeenClear.through` of each (pose, sweep) of `views` for the same points, in
    one pass over the sweeps' sectors stacked (a scan looks back at 3 s of sweeps: one
    numpy pass instead of one per sweep). Sweeps with fewer sectors are padded with sectors
    that lie nowhere and see nothing."""
    sectors = max(len(view.bearings_rad) for _, view in views)
    bearings = np.full((len(views), sectors), np.nan)
    distances = np.full((len(views), sectors), -np.inf)
    for k, (_, view) in enumerate(views):
        bearings[k, :len(view.bearings_rad)] = view.bearings_rad
        distances[k, :len(view.distances_m)] = view.distances_m
    poses = np.array([pose for pose, _ in views], dtype=float)
    half_width = inner_share * np.array([view.sector_width_rad for _, view in views]) / 2
    reach = np.array([view.max_range_m for _, view in views]) - edge_m
    offset = points[None, :, :] - poses[:, None, :2]
    distance = np.hypot(offset[..., 0], offset[..., 1])
    bearing = np.arctan2(offset[..., 1], offset[..., 0]) - poses[:, 2:]
    # Which sector each point lies in (angle differences wrapped to [-pi, pi)), if any.
    apart = np.abs(np.remainder(bearing[:, :, None] - bearings[:, None, :] + math.pi, math.tau)
                   - math.pi)
    inside = apart <= half_width[:, None, None]
    seen = distances[:, None, :] > distance[:, :, None] + beyond_m
    through: np.ndarray = np.any(inside & seen, axis=2) & (distance < reach[:, None])
    return through


@dataclass(slots=True)
class RangeTrack:
    """One object followed over scans: a constant-velocity filter and what it covered."""

    number: int
    state: np.ndarray  # x_m, y_m, vx_mps, vy_mps at `updated_s`
    cov: np.ndarray  # (4, 4)
    updated_s: float
    born: tuple[float, float]  # where it was first seen
    radius_m: float  # covers the hits of every cluster it took, about the centroid
    updates: int = 1
    moving: bool = False
    seen_through: int = 0  # places it was hit at that a sweep saw through, before or after
    hit: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (t_s, (N, 2) places)

    def predicted(self, t_s: float, accel_sigma_mps2: float) -> tuple[np.ndarray, np.ndarray]:
        """State and covariance at t_s (not before `updated_s`)."""
        dt = max(0.0, t_s - self.updated_s)
        f = np.eye(4)
        f[0, 2] = f[1, 3] = dt
        # Discrete white-noise acceleration, per axis [[dt^4/4, dt^3/2], [dt^3/2, dt^2]].
        q1 = accel_sigma_mps2 ** 2 * np.array([[dt ** 4 / 4, dt ** 3 / 2],
                                               [dt ** 3 / 2, dt ** 2]])
        q = np.zeros((4, 4))
        q[np.ix_([0, 2], [0, 2])] = q1
        q[np.ix_([1, 3], [1, 3])] = q1
        state: np.ndarray = f @ self.state
        cov: np.ndarray = f @ self.cov @ f.T + q
        return state, cov

    def speed_mps(self) -> float:
        return math.hypot(self.state[2], self.state[3])

    def speed_sigma_mps(self) -> float:
        """1-sigma of the speed along the estimated velocity."""
        v = self.state[2:]
        speed = float(np.hypot(*v))
        if speed == 0.0:
            return math.sqrt(max(self.cov[2, 2], self.cov[3, 3]))
        u = v / speed
        return math.sqrt(float(u @ self.cov[2:, 2:] @ u))

    def obstacle(self) -> MovingObstacle:
        return MovingObstacle(
            key=f"track:{self.number}", x_m=float(self.state[0]), y_m=float(self.state[1]),
            vx_mps=float(self.state[2]), vy_mps=float(self.state[3]), radius_m=self.radius_m,
            sigma_m=math.sqrt(max(self.cov[0, 0], self.cov[1, 1])), seen_s=self.updated_s)


def clusters(points: np.ndarray, gap_m: float) -> list[np.ndarray]:
    """Indices of `points` (N, 2) grouped by single linkage: chains of neighbours closer than
    `gap_m` are one group (groups in order of their first point)."""
    n = len(points)
    near = np.hypot(*(points[:, None, :] - points[None, :, :]).transpose(2, 0, 1)) < gap_m
    label = np.full(n, -1)
    groups: list[np.ndarray] = []
    for first in range(n):
        if label[first] >= 0:
            continue
        label[first] = len(groups)
        members, frontier = [first], [first]
        while frontier:
            fresh = np.flatnonzero(near[frontier].any(axis=0) & (label < 0))
            label[fresh] = len(groups)
            members.extend(fresh.tolist())
            frontier = fresh.tolist()
        groups.append(np.array(sorted(members)))
    return groups


def _steep(points: np.ndarray, pose: tuple[float, float, float], least_rad: float,
           ) -> np.ndarray:
    """(N,) whether each of one cluster's hits (in sector order) is inside the cluster, not at
    its ends, and on a face met at least `least_rad` from its surface by the ray from `pose`.
    (An end may be a corner, which the next sweep's rays can pass beside.)"""
    steep = np.zeros(len(points), dtype=bool)
    if len(points) < 3:
        return steep
    tangent = points[2:] - points[:-2]  # along the face, from the neighbouring hits
    ray = points[1:-1] - pose[:2]
    cross = np.abs(ray[:, 0] * tangent[:, 1] - ray[:, 1] * tangent[:, 0])
    norms = np.hypot(*ray.T) * np.hypot(*tangent.T)
    with np.errstate(invalid="ignore", divide="ignore"):
        steep[1:-1] = cross / norms >= math.sin(least_rad)
    return steep


class RangeTracker:
    """Tracks of the range objects; `update` takes one scan's hits."""

    def __init__(self, params: RangeTrackParams | None = None) -> None:
        self.params = params or RangeTrackParams()
        self.tracks: dict[int, RangeTrack] = {}
        self._numbers = itertools.count(1)
        self._views: list[tuple[float, tuple[float, float, float], SeenClear]] = []

    def update(self, points: np.ndarray, time_s: float, pose: tuple[float, float, float],
               view: SeenClear | None) -> tuple[list[int], list[int]]:
        """Take one scan's hits (N, 2) seen at time_s from `pose` (x_m, y_m, yaw_rad), with
        what its sweep saw (`view`; without it, the scan's hits are followed but neither see
        through nor are places to be seen through): the track number of each hit, and the
        tracks found moving by this scan. Stale tracks go first."""
        p = self.params
        for number in [n for n, t in self.tracks.items() if time_s - t.updated_s > p.stale_s]:
            del self.tracks[number]
        if view is not None:
            self._look_through(pose, view, time_s)
        labels = [0] * len(points)
        if len(points) == 0:
            self._remember(time_s, pose, view)
            return labels, []
        groups = clusters(points, p.cluster_gap_m)
        centroids = np.array([points[g].mean(axis=0) for g in groups])
        tracks = list(self.tracks.values())
        predictions = [t.predicted(time_s, p.accel_sigma_mps2) for t in tracks]
        pairs: list[tuple[float, int, int]] = []  # (distance, track, cluster) in the gate
        for ti, (state, cov) in enumerate(predictions):
            gate = p.gate_m + 3 * math.sqrt(max(cov[0, 0], cov[1, 1]) + p.hit_sigma_m ** 2)
            distances = np.hypot(*(centroids - state[:2]).T)
            pairs.extend((float(d), ti, ci) for ci, d in enumerate(distances) if d < gate)
        taken_tracks: set[int] = set()
        owner: dict[int, RangeTrack] = {}
        for _, ti, ci in sorted(pairs):
            if ti not in taken_tracks and ci not in owner:
                taken_tracks.add(ti)
                owner[ci] = tracks[ti]
        places = [points[g][_steep(points[g], pose, math.radians(p.steep_deg))] for g in groups]
        seen_before = self._seen_before(places) if view is not None else []
        turned = []
        for ci, group in enumerate(groups):
            spread = float(np.hypot(*(points[group] - centroids[ci]).T).max())
            track = owner.get(ci)
            if track is None:
                track = self._start(centroids[ci], spread, time_s)
            else:
                state, cov = predictions[tracks.index(track)]
                self._correct(track, state, cov, centroids[ci], spread, time_s)
            if view is not None:
                track.seen_through += seen_before[ci]
                if len(places[ci]):
                    track.hit.append((time_s, places[ci]))
            if not track.moving and self._moves(track):
                track.moving = True
                turned.append(track.number)
            for k in group.tolist():
                labels[k] = track.number
        self._remember(time_s, pose, view)
        return labels, turned

    def moving(self, now_s: float) -> tuple[MovingObstacle, ...]:
        """The tracks found moving and seen within `stale_s` of now_s."""
        return tuple(t.obstacle() for t in self.tracks.values()
                     if t.moving and now_s - t.updated_s <= self.params.stale_s)

    def _remember(self, time_s: float, pose: tuple[float, float, float],
                  view: SeenClear | None) -> None:
        """Keep the sweeps of the last `recall_s` (`_seen_before` looks back through them)."""
        self._views = [v for v in self._views if time_s - v[0] <= self.params.recall_s]
        if view is not None:
            self._views.append((time_s, pose, view))

    def _seen_before(self, places: list[np.ndarray]) -> list[int]:
        """How many of each cluster's places an earlier sweep saw through: the object came
        there (a box walking into a part of the room seen empty)."""
        counts = [0] * len(places)
        if not self._views or not any(len(mine) for mine in places):
            return counts
        p = self.params
        views = [(pose, view) for _, pose, view in self._views]
        through: np.ndarray = np.any(seen_through(views, np.concatenate(places), p.through_m,
                                                  p.range_edge_m), axis=0)
        start = 0
        for k, mine in enumerate(places):
            counts[k] = int(through[start:start + len(mine)].sum())
            start += len(mine)
        return counts

    def _look_through(self, pose: tuple[float, float, float], view: SeenClear,
                      time_s: float) -> None:
        """Count (and forget) the places each track was hit at lately that `view` sees
        through (every track's places in one pass)."""
        p = self.params
        recent = [(track, t_s, places) for track in self.tracks.values()
                  for t_s, places in track.hit if time_s - t_s <= p.recall_s]
        for track in self.tracks.values():
            track.hit = []
        if not recent:
            return
        through = seen_through([(pose, view)], np.concatenate([places for *_, places in recent]),
                               p.through_m, p.range_edge_m)[0]
        start = 0
        for track, t_s, places in recent:
            mine = through[start:start + len(places)]
            start += len(places)
            track.seen_through += int(mine.sum())
            if not mine.all():
                track.hit.append((t_s, places[~mine]))

    def _start(self, centre: np.ndarray, spread_m: float, time_s: float) -> RangeTrack:
        p = self.params
        cov = np.diag([p.hit_sigma_m ** 2] * 2 + [p.initial_speed_sigma_mps ** 2] * 2)
        x, y = float(centre[0]), float(centre[1])
        track = RangeTrack(next(self._numbers), np.array([x, y, 0.0, 0.0]), cov, time_s,
                           (x, y), max(p.min_radius_m, spread_m))
        self.tracks[track.number] = track
        return track

    def _correct(self, track: RangeTrack, state: np.ndarray, cov: np.ndarray,
                 centre: np.ndarray, spread_m: float, time_s: float) -> None:
        """The Kalman update of the predicted (state, cov) with a measured centroid."""
        h = np.eye(2, 4)
        s = h @ cov @ h.T + np.eye(2) * self.params.hit_sigma_m ** 2
        gain = cov @ h.T @ np.linalg.inv(s)
        track.state = state + gain @ (centre - h @ state)
        track.cov = (np.eye(4) - gain @ h) @ cov
        track.updated_s = max(track.updated_s, time_s)
        track.updates += 1
        track.radius_m = max(track.radius_m, spread_m)

    def _moves(self, track: RangeTrack) -> bool:
        p = self.params
        speed = track.speed_mps()
        travelled = math.dist(track.born, (float(track.state[0]), float(track.state[1])))
        return (track.updates >= p.min_updates and speed > p.moving_speed_mps
                and speed > p.moving_sigmas * track.speed_sigma_mps()
                and travelled >= p.moving_travel_m and track.seen_through >= p.min_seen_through)
