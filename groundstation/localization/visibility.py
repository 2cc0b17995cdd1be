"""Which tiles a camera sees whole from a pose: the ground truth for detection tests."""

from __future__ import annotations

import numpy as np

from groundstation.localization.camera import CameraModel
from groundstation.localization.pattern import FloorPattern
from groundstation.types import Pose


def whole_tiles_in_view(
    pose: Pose,
    camera: CameraModel,
    floor: FloorPattern,
    margin_px: float = 2.0,
    *,
    inner: bool = False,
) -> list[tuple[int, int]]:
    """Codes of the tiles whose whole frame projects at least `margin_px` inside the image.

    With `inner`, the white square inside the frame (all a code needs) instead of the frame.
    """
    half = (floor.white_side_m if inner else floor.tile_side_m) / 2
    square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    codes = floor.codes
    centres = np.array([floor.tile_centre_m(i, j) for i, j in codes])
    corners = (centres[:, None, :] + square[None]).reshape(-1, 2)
    pixels = camera.project(np.column_stack([corners, np.zeros(len(corners))]), pose)
    with np.errstate(invalid="ignore"):
        inside = (
            (pixels[:, 0] >= margin_px)
            & (pixels[:, 0] <= camera.width_px - 1 - margin_px)
            & (pixels[:, 1] >= margin_px)
            & (pixels[:, 1] <= camera.height_px - 1 - margin_px)
        ).reshape(len(codes), 4)
    whole = np.asarray(inside.all(axis=1), dtype=bool)
    return [code for k, code in enumerate(codes) if whole[k]]
