"""Plane homographies from a tile's square to each candidate quadrilateral, and applying them.

Arrays carry a leading candidate axis, so a frame costs a fixed number of numpy calls however
many tiles it shows.
"""

from __future__ import annotations

import cv2
import numpy as np

from groundstation.localization.camera import FloatArray

CORNER_SIGNS = np.array([[-1.0, 1.0], [1.0, 1.0], [1.0, -1.0], [-1.0, -1.0]])
"""Tile-coordinate directions of the corners TL, TR, BR, BL (times the square's half-side)."""


def square_to_quads(corners_px: FloatArray, half_side_m: float) -> FloatArray:
    """Homographies (N, 3, 3) taking tile coordinates to the image, one per quad (N, 4, 2).

    Corners TL, TR, BR, BL are the images of (-d, d), (d, d), (d, -d), (-d, -d), d being
    `half_side_m`. The quads come from convex contours with sides of several pixels, so none
    is degenerate.
    """
    square = (CORNER_SIGNS * half_side_m).astype(np.float32)
    quads = corners_px.astype(np.float32)
    return np.array([cv2.getPerspectiveTransform(square, quad) for quad in quads]).reshape(-1, 3, 3)


def apply(homographies: FloatArray, points: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Map points (P, 2), shared by all, through homographies (N, 3, 3): x and y, each (N, P)."""
    homogeneous = np.vstack([points.T, np.ones(len(points))])  # (3, P)
    mapped = (homographies.reshape(-1, 3) @ homogeneous).reshape(len(homographies), 3, -1)
    with np.errstate(all="ignore"):
        x: FloatArray = mapped[:, 0] / mapped[:, 2]
        y: FloatArray = mapped[:, 1] / mapped[:, 2]
    return x, y
