"""Sub-pixel corners of the tile frames (cv2.cornerSubPix, one call per window size).

cornerSubPix moves a corner to where the image gradients around it point at it, which for
the corner of a square is the corner itself whatever the blur (up to a shrink that is the
same at all four corners, so it cancels in the tile's centre and heading). Its window must
hold the corner's two edges and nothing else: for the ring's outer corner the nearest other
edge is the frame's inside, one frame width away; for the white square's corner it is a
black cell one gap away. The window is therefore a fraction of that clearance, taken from
each candidate's own size in pixels.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

from groundstation.localization.camera import FloatArray
from groundstation.localization.grey_input import GreyImage

MIN_WINDOW_PX = 2
MAX_WINDOW_PX = 8
WINDOW_CLEARANCE_FRACTION = 0.75
"""Half-window as a fraction of the distance to the next edge."""
MAX_MOVE_CLEARANCE_FRACTION = 0.75
"""Largest move of a corner, as a fraction of the distance to the next edge."""
_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)


def half_window_px(clearance_px: float) -> int:
    """cornerSubPix half-window for a corner whose next edge is `clearance_px` away."""
    window = math.floor(WINDOW_CLEARANCE_FRACTION * clearance_px)
    return min(MAX_WINDOW_PX, max(MIN_WINDOW_PX, window))


def refine(
    grey: GreyImage, corners_px: FloatArray, clearance_px: list[float]
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Refined corners (N, 4, 2), and whether each quad's corners stayed near their start.

    `clearance_px` (one per quad) is the distance from its corners to the next edge; a
    corner that moved by more than `MAX_MOVE_CLEARANCE_FRACTION` of it may have slid to
    another corner of the frame, and its quad is not trusted.
    """
    windows = [half_window_px(clearance) for clearance in clearance_px]
    refined = corners_px.astype(np.float32)
    for window in set(windows):
        chosen = [k for k, w in enumerate(windows) if w == window]
        points = refined[chosen].reshape(-1, 1, 2)
        size = (window, window)
        refined[chosen] = cv2.cornerSubPix(grey, points, size, (-1, -1), _CRITERIA).reshape(
            -1, 4, 2
        )
    moved_sq = ((refined - corners_px) ** 2).sum(axis=2).max(axis=1)
    limit = MAX_MOVE_CLEARANCE_FRACTION * np.array(clearance_px)
    return refined.astype(np.float64), moved_sq <= limit**2
