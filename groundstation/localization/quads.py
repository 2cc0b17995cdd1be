"""Finding the tile frames: local threshold, contours, convex quadrilaterals (Fig. 5, first half).

The threshold is OpenCV's adaptive mean threshold: a pixel is dark if it is darker than the
mean of its square neighbourhood by more than an offset. The neighbourhood is about half a
tile across (from the expected tile size in pixels), so a frame pixel always sees white paper
on both sides of the frame and the decision follows light that changes across the image; a
global or Otsu threshold does not (one light gradient and half the tiles vanish), and Otsu
per region needs regions that are again about a tile wide, which is what the mean window is.

A tile's black ring is one blob of the dark mask, and its outer boundary the candidate (only
external contours are traced). The white square inside the ring is one blob of the inverse
mask, nested in the floor's; the localizer looks there when the dark mask gave nothing
readable (on a floor as dark as the ink the ring and the floor around it run together), so
such a tile is still found from the inside. The per-contour loop stays on plain floats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from groundstation.localization.camera import FloatArray
from groundstation.localization.grey_input import GreyImage

APPROX_EPSILON_PERIMETER = 0.04
"""Douglas-Peucker tolerance, per contour length (a frame's rounded corners stay corners)."""
MAX_SIDE_RATIO = 1.6
_SPECK_KERNEL = np.ones((3, 3), np.uint8)
"""Longest over shortest side: a tile seen obliquely is far squarer than this."""


@dataclass(frozen=True)
class QuadCandidates:
    """Quadrilaterals found in one mask."""

    corners_px: FloatArray
    """(N, 4, 2) image corners, clockwise on screen (x right, y down)."""
    mean_side_px: FloatArray
    """(N,) mean side length."""


def odd_window_px(size_px: float) -> int:
    """The odd window side, at least 3, closest to `size_px`."""
    return max(3, round((size_px - 1) / 2) * 2 + 1)


def dark_mask(grey: GreyImage, *, window_px: int, offset_grey: float) -> GreyImage:
    """255 where a pixel is darker than its window's mean by more than `offset_grey`."""
    mask: GreyImage = cv2.adaptiveThreshold(
        grey, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, window_px, offset_grey
    )
    return mask


def without_specks(mask: GreyImage) -> GreyImage:
    """The mask opened by a 3 x 3 square: specks and lines under 3 px wide go, rings stay.

    Sensor noise puts thousands of one-pixel specks in a thresholded frame, each one a
    contour for findContours to trace and hand over; the opening removes them for 25 us.
    """
    opened: GreyImage = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _SPECK_KERNEL)
    return opened


def find_quads(
    mask: GreyImage,
    *,
    min_side_px: float,
    max_side_px: float,
    max_candidates: int,
    nested: bool = False,
) -> QuadCandidates:
    """Convex quadrilaterals bounding the mask's blobs, none touching the image border.

    Only the outermost blobs unless `nested` (a white square lies inside the floor's blob
    when the floor is lighter than the threshold around the ring).
    """
    retrieval = cv2.RETR_LIST if nested else cv2.RETR_EXTERNAL
    contours, _ = cv2.findContours(mask, retrieval, cv2.CHAIN_APPROX_NONE)
    min_perimeter = 4 * min_side_px
    sized = [contour for contour in contours if len(contour) >= min_perimeter]
    if len(sized) > max_candidates:
        sized.sort(key=lambda contour: -len(contour))  # keep the largest when capped
    height, width = mask.shape
    quads: list[list[tuple[float, float]]] = []
    sides: list[float] = []
    for contour in sized:
        found = _quad(contour, width, height, min_side_px, max_side_px)
        if found is not None:
            quads.append(found[0])
            sides.append(found[1])
            if len(quads) >= max_candidates:
                break
    if not quads:
        return QuadCandidates(corners_px=np.zeros((0, 4, 2)), mean_side_px=np.zeros(0))
    return QuadCandidates(
        corners_px=np.array(quads, dtype=np.float64), mean_side_px=np.array(sides)
    )


def _quad(
    contour: NDArray[np.int32], width: int, height: int, min_side_px: float, max_side_px: float
) -> tuple[list[tuple[float, float]], float] | None:
    """The contour's corners clockwise on screen and mean side, if it may be a tile square."""
    x, y, w, h = cv2.boundingRect(contour)
    if x <= 1 or y <= 1 or x + w >= width - 1 or y + h >= height - 1:
        return None  # touches the border: possibly a tile cut by the frame's edge
    poly = cv2.approxPolyDP(contour, APPROX_EPSILON_PERIMETER * len(contour), True)
    if len(poly) != 4 or not cv2.isContourConvex(poly):
        return None
    points = [(float(px), float(py)) for px, py in poly.reshape(4, 2).tolist()]
    sides = [math.dist(points[k], points[(k + 1) % 4]) for k in range(4)]
    shortest, longest = min(sides), max(sides)
    if shortest < min_side_px or longest > max_side_px or longest > MAX_SIDE_RATIO * shortest:
        return None
    twice_area = sum(
        points[k][0] * points[(k + 1) % 4][1] - points[(k + 1) % 4][0] * points[k][1]
        for k in range(4)
    )
    return (points if twice_area > 0 else points[::-1]), sum(sides) / 4
