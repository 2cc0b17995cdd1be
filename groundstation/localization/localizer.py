"""Pattern-based localization (paper section III, Fig. 5): one camera frame -> the drone's pose.

    grey -> adaptive threshold -> contours -> convex quads                     (quads.py)
         -> sub-pixel corners (corners.py) -> homography (homography.py)
         -> 9 x 9 sites -> certain colours -> one orientation -> code (eq. 2) (reader.py)
            (11 x 11 sites and four check bits for the extended code, pattern.py)
         -> tilt-corrected corner offsets -> pose per candidate                (pose.py)
         -> candidates cross-checked -> one fit over all of them -> Fix

Nothing is reported that was not read with certainty: every site of a tile must be clearly
black or white, the structure must fit exactly one orientation, the frame must be square once
the tilt is undone, its size must agree with the altitude, and when several tiles are in view
they must agree on where the drone is (a strict majority of them, each agreeing with all the
others of it), or nothing is returned.
"""

from __future__ import annotations

import cmath
import itertools
import math
import numbers
from dataclasses import dataclass

import cv2
import numpy as np

from groundstation.config import require
from groundstation.localization import corners
from groundstation.localization.camera import CameraModel
from groundstation.localization.fix import Fix
from groundstation.localization.grey_input import GreyImage, to_grey
from groundstation.localization.homography import CORNER_SIGNS, square_to_quads
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.pose import PlanarFit, fit_pose, unit_height_offsets
from groundstation.localization.quads import (
    dark_mask,
    find_quads,
    odd_window_px,
    without_specks,
)
from groundstation.localization.reader import read_tiles
from groundstation.types import wrap_angle_rad

SQUARE_CORNERS = [complex(u, v) for u, v in CORNER_SIGNS.tolist()]
"""Corners TL, TR, BR, BL of a square of half-side 1, as complex tile coordinates u + iv."""


@dataclass(frozen=True)
class LocalizerParams:
    """Detector and pose thresholds; docs/localization.md explains each choice."""

    nominal_altitude_m: float = 1.20
    """Altitude assumed for the expected tile size in pixels when none is given."""
    threshold_window_tile_fraction: float = 0.5
    """Adaptive-threshold window side, as a fraction of the expected tile side in pixels."""
    threshold_offset_grey: float = 7.0
    """A pixel is dark when it is this much darker than its window's mean."""
    min_tile_side_px: float = 28.0
    """Smallest outer tile side read (frame 2.8 px, cells 5.6 px, gaps 1.4 px): 2.3 m up."""
    max_candidates: int = 48
    """Quadrilaterals examined per frame at most (the largest first)."""
    min_contrast_grey: float = 30.0
    """Least white-minus-black difference of the fitted references anywhere on a tile."""
    decision_margin: float = 0.20
    """Cells and frame: black below 0.5 - margin, white above 0.5 + margin (0 black, 1 white)."""
    gap_level: float = 0.30
    """Gaps: the level between black and white (blur greys a thin white gap, not the bar)."""
    gap_margin: float = 0.10
    """Gaps: black below gap_level - gap_margin, white above gap_level + gap_margin."""
    max_shape_error: float = 0.02
    """RMS corner residual of the tilt-corrected frame against a square, per tile side."""
    min_altitude_m: float = 0.15
    """Lowest altitude that a tile's apparent size may imply."""
    max_altitude_m: float = 8.0
    """Highest altitude that a tile's apparent size may imply."""
    max_altitude_mismatch: float = 0.25
    """Largest relative difference between a given altitude and a tile's apparent size."""
    max_tile_disagreement_m: float = 0.10
    """Tiles in one frame must put the drone within this distance of each other."""
    max_tile_yaw_disagreement_rad: float = 0.10
    """... and its heading within this angle."""
    quality_residual_px: float = 0.5
    """RMS corner residual (pixels) at which the geometric part of the quality halves."""

    def __post_init__(self) -> None:
        positive = (
            "nominal_altitude_m",
            "threshold_window_tile_fraction",
            "min_tile_side_px",
            "min_contrast_grey",
            "max_shape_error",
            "min_altitude_m",
            "max_altitude_mismatch",
            "max_tile_disagreement_m",
            "max_tile_yaw_disagreement_rad",
            "quality_residual_px",
        )
        for name in positive:
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, name, "must be positive")
        require(
            math.isfinite(self.threshold_offset_grey) and self.threshold_offset_grey >= 0,
            "threshold_offset_grey",
            "must be >= 0",
        )
        require(self.max_candidates >= 1, "max_candidates", "must be at least 1")
        require(0 <= self.decision_margin < 0.5, "decision_margin", "must be in [0, 0.5)")
        require(
            0 <= self.gap_margin < self.gap_level < 1 - self.gap_margin,
            "gap_margin",
            "must leave gap_level - gap_margin and gap_level + gap_margin inside (0, 1)",
        )
        require(
            self.max_altitude_m > self.min_altitude_m,
            "max_altitude_m",
            "must exceed min_altitude_m",
        )


@dataclass(frozen=True)
class _Candidate:
    """A quad whose code was read and whose own geometry passed."""

    code: tuple[int, int]
    room_m: list[complex]  # room points x + iy of its four corners
    offsets: list[complex]  # the corners' unit-height offsets q
    own: PlanarFit  # where it alone puts the drone, with a free scale
    margin: float  # the smallest decision margin of its cells


@dataclass(frozen=True)
class _Ring:
    """Which square of the frame a mask's quads are: the ring's outside, or the white inside."""

    half_side_m: float
    clearance_m: float  # from a corner to the next edge: the frame's width, or a gap
    nested: bool  # its blobs lie inside others


class Localizer:
    """Reads floor tiles in bottom-camera frames and returns the drone's pose (a `Fix`)."""

    def __init__(
        self,
        floor: FloorPattern,
        camera: CameraModel,
        params: LocalizerParams | None = None,
    ) -> None:
        self.floor = floor
        self.camera = camera
        self.params = params or LocalizerParams()
        self._outside = _Ring(floor.tile_side_m / 2, floor.frame_width_m, nested=False)
        self._inside = _Ring(floor.white_side_m / 2, floor.cell_gap_m, nested=True)

    def locate(
        self,
        image: object,
        *,
        altitude_m: float | None = None,
        roll_rad: float = 0.0,
        pitch_rad: float = 0.0,
    ) -> Fix | None:
        """The pose read from `image`, or None when no tile is read with certainty.

        `altitude_m` (the camera's height above the floor, from telemetry) fixes the scale;
        without it the tiles' apparent size gives it. `roll_rad` and `pitch_rad` (telemetry)
        undo the tilt of the optical axis. Never raises for bad data: an image that cannot be
        a frame of this camera, or telemetry that is not a finite number, gives None.
        """
        if not (_is_finite_number(roll_rad) and _is_finite_number(pitch_rad)):
            return None
        p = self.params
        if altitude_m is not None:
            # Outside the readable heights (on the floor, during take-off) there is no fix.
            if not (_is_finite_number(altitude_m)
                    and p.min_altitude_m <= altitude_m <= p.max_altitude_m):
                return None
            altitude_m = float(altitude_m)
        grey = to_grey(image)
        if grey is None or grey.shape != (self.camera.height_px, self.camera.width_px):
            return None
        if self.camera.has_distortion:
            map_x, map_y = self.camera.undistortion_maps
            grey = cv2.remap(grey, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        expected_side_px = self.camera.fx_px * self.floor.tile_side_m / (
            altitude_m or p.nominal_altitude_m
        )
        dark = dark_mask(
            grey,
            window_px=odd_window_px(p.threshold_window_tile_fraction * expected_side_px),
            offset_grey=p.threshold_offset_grey,
        )
        attitude = (float(roll_rad), float(pitch_rad))
        rings = without_specks(dark)
        candidates = self._candidates(grey, rings, self._outside, altitude_m, *attitude)
        if not candidates:
            # Nothing read from the rings' outsides: try the white squares inside them.
            squares = cv2.bitwise_not(rings)  # the opening only removed dark specks
            candidates = self._candidates(grey, squares, self._inside, altitude_m, *attitude)
        return self._combine(candidates, altitude_m) if candidates else None

    def _candidates(
        self,
        grey: GreyImage,
        mask: GreyImage,
        ring: _Ring,
        altitude_m: float | None,
        roll_rad: float,
        pitch_rad: float,
    ) -> list[_Candidate]:
        """The mask's quads refined, read and checked each on its own (the arrays at once)."""
        p = self.params
        floor = self.floor
        quads = find_quads(
            mask,
            min_side_px=p.min_tile_side_px * 2 * ring.half_side_m / floor.tile_side_m,
            max_side_px=float(math.hypot(*grey.shape)),
            max_candidates=p.max_candidates,
            nested=ring.nested,
        )
        if len(quads.mean_side_px) == 0:
            return []
        clearance_px = quads.mean_side_px * (ring.clearance_m / (2 * ring.half_side_m))
        refined, stayed = corners.refine(grey, quads.corners_px, clearance_px.tolist())
        placement = square_to_quads(refined, ring.half_side_m)
        placed = np.flatnonzero(stayed)
        reading = read_tiles(
            grey,
            placement[placed],
            floor,
            min_contrast_grey=p.min_contrast_grey,
            decision_margin=p.decision_margin,
            gap_level=p.gap_level,
            gap_margin=p.gap_margin,
        )
        read = placed[reading.readable]
        if read.size == 0:
            return []
        all_offsets = unit_height_offsets(
            refined[read].reshape(-1, 2), self.camera, roll_rad, pitch_rad
        ).reshape(-1, 4)
        found = []
        for offsets, code, turns, margin in zip(
            all_offsets.tolist(),
            reading.codes[reading.readable].tolist(),
            reading.quarter_turns[reading.readable].tolist(),
            reading.margin[reading.readable].tolist(),
            strict=True,
        ):
            # Each corner in the room: its tile coordinates turned into the tile's own
            # orientation (k quarter turns), then moved to the tile's centre.
            centre = complex(*floor.tile_centre_m(*code))
            turn = ring.half_side_m * 1j**turns
            room_m = [centre + turn * corner for corner in SQUARE_CORNERS]
            candidate = self._checked(room_m, offsets, (code[0], code[1]), margin, altitude_m)
            if candidate is not None:
                found.append(candidate)
        return found

    def _checked(
        self,
        room_m: list[complex],
        offsets: list[complex],
        code: tuple[int, int],
        margin: float,
        altitude_m: float | None,
    ) -> _Candidate | None:
        """The candidate if its tilt-corrected frame is square and its size plausible."""
        p = self.params
        if not all(cmath.isfinite(q) for q in offsets):
            return None  # a corner above the horizon
        own = fit_pose(room_m, offsets, None)
        if own is None or own.rms_residual_m > p.max_shape_error * self.floor.tile_side_m:
            return None
        if not p.min_altitude_m <= own.altitude_m <= p.max_altitude_m:
            return None
        if altitude_m is not None and abs(own.altitude_m / altitude_m - 1) > (
            p.max_altitude_mismatch
        ):
            return None
        return _Candidate(code=code, room_m=room_m, offsets=offsets, own=own, margin=margin)

    def _combine(self, found: list[_Candidate], altitude_m: float | None) -> Fix | None:
        """Cross-check the candidates against each other, then fit all the trusted ones."""
        p = self.params

        def agree(a: _Candidate, b: _Candidate) -> bool:
            # A candidate's own scale may be off by a few per cent, which moves the place it
            # gives by millimetres: far inside the tolerance, and far from the half metre
            # that a wrong code moves it.
            turn = abs(wrap_angle_rad(a.own.yaw_rad - b.own.yaw_rad))
            near = abs(a.own.centre_m - b.own.centre_m) <= p.max_tile_disagreement_m
            return near and turn <= p.max_tile_yaw_disagreement_rad

        # The same code twice means a reading is wrong (each code is laid once), unless the
        # two agree (then they are the same tile); a wrong code is not trusted at all.
        tiles: dict[tuple[int, int], list[_Candidate]] = {}
        for candidate in found:
            tiles.setdefault(candidate.code, []).append(candidate)
        trusted = [
            members
            for members in tiles.values()
            if all(agree(a, b) for a, b in itertools.combinations(members, 2))
        ]
        if not trusted:
            return None
        pairs = [[agree(a[0], b[0]) for b in trusted] for a in trusted]
        best = max(range(len(trusted)), key=lambda t: sum(pairs[t]))
        group = [t for t in range(len(trusted)) if pairs[best][t]]
        if 2 * len(group) <= len(trusted) or not all(pairs[a][b] for a in group for b in group):
            return None  # no strict majority of mutually consistent tiles
        chosen = [candidate for t in group for candidate in trusted[t]]
        fit = fit_pose(
            [point for c in chosen for point in c.room_m],
            [offset for c in chosen for offset in c.offsets],
            altitude_m,
        )
        if fit is None or not p.min_altitude_m <= fit.altitude_m <= p.max_altitude_m:
            return None
        read = sorted(
            (trusted[t][0].code for t in group),
            key=lambda code: abs(complex(*self.floor.tile_centre_m(*code)) - fit.centre_m),
        )
        residual_px = fit.rms_residual_m * self.camera.fx_px / fit.altitude_m
        return Fix(
            x_m=fit.centre_m.real,
            y_m=fit.centre_m.imag,
            yaw_rad=wrap_angle_rad(fit.yaw_rad),
            altitude_m=fit.altitude_m,
            quality=self._quality(chosen, residual_px, altitude_m),
            tiles_read=tuple(read),
        )

    def _quality(
        self, chosen: list[_Candidate], residual_px: float, altitude_m: float | None
    ) -> float:
        """Contrast certainty x geometric consistency x altitude agreement, each in 0..1."""
        p = self.params
        margin = min(c.margin for c in chosen)
        contrast = min(1.0, max(0.0, (margin - p.decision_margin) / (0.5 - p.decision_margin)))
        geometry = 1.0 / (1.0 + (residual_px / p.quality_residual_px) ** 2)
        agreement = 1.0
        if altitude_m is not None:
            worst = max(abs(c.own.altitude_m / altitude_m - 1) for c in chosen)
            agreement = max(0.0, 1.0 - worst / p.max_altitude_mismatch)
        return contrast * geometry * agreement


def _is_finite_number(value: object) -> bool:
    """A real number (not a bool) that is finite."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    return math.isfinite(float(value))
