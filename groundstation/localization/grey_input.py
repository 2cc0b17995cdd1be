"""Turning whatever a camera reader hands over into an 8-bit grey image, or refusing it.

Accepted: 2-D arrays, (H, W, 1), BGR (H, W, 3) and BGRA (H, W, 4) in OpenCV's channel order,
of any integer, boolean or floating type. uint8 is used as it is; any other type is stretched
linearly from its minimum to its maximum (the detector thresholds locally, so only relative
grey levels matter). Refused (None): not an array, empty, fewer than `min_side_px` pixels a
side, another channel count, or any non-finite value (a NaN pixel is a broken frame, not a
black one).
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

GreyImage = NDArray[np.uint8]


def to_grey(image: object, min_side_px: int = 8) -> GreyImage | None:
    """A contiguous uint8 grey copy or view of `image`, or None if it cannot be one."""
    if not isinstance(image, np.ndarray):
        return None
    array: np.ndarray = image
    if array.ndim == 3 and array.shape[2] == 1:
        array = array[:, :, 0]
    if array.ndim not in (2, 3) or min(array.shape[:2]) < min_side_px:
        return None
    if array.ndim == 3 and array.shape[2] not in (3, 4):
        return None
    if array.dtype == np.bool_:
        array = array.astype(np.uint8) * 255
    elif array.dtype != np.uint8:
        if not (np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating)):
            return None
        values = array.astype(np.float32)
        if not np.isfinite(values).all():
            return None
        low, high = float(values.min()), float(values.max())
        if high <= low:
            return None  # a flat image holds no tile
        array = np.clip((values - low) * (255.0 / (high - low)), 0, 255).astype(np.uint8)
    if array.ndim == 3:
        code = cv2.COLOR_BGR2GRAY if array.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        array = cv2.cvtColor(np.ascontiguousarray(array), code)
    grey: GreyImage = np.ascontiguousarray(array)
    return grey
