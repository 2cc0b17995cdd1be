"""The drone's (x, y, yaw) from tile corners seen in the image, with the tilt undone.

The paper reads the position off the pattern as if the camera always looked straight down.
A drone tilts whenever it accelerates, and at height h a tilt of theta moves the point seen at
the image centre by h tan(theta) (21 cm at 1.2 m and 10 deg), so the attitude from telemetry
is taken out first: each corner's pixel becomes a camera ray, the ray is rotated by the tilt
R_tilt = Ry(-pitch) Rx(roll) into the heading frame (room axes turned by the unknown yaw) and
cut with the floor one unit below, giving q (metres per metre of height). A room corner P
(known from the tile's code) and its q then satisfy, as complex numbers x + iy,

    P = c + h e^{i yaw} q

which with h from telemetry is a 2-D rigid fit and without it a 2-D similarity fit whose scale
is h (the tile's apparent size). Both have closed-form least-squares solutions (Umeyama 1991):
with centred P' and q', a = sum(conj(q') P') / sum(|q'|^2) gives yaw = arg a and the free
h = |a|, and c = mean(P) - h e^{i yaw} mean(q).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from groundstation.localization.camera import CAMERA_TO_BODY, CameraModel, FloatArray, tilt_rotation

ComplexArray = NDArray[np.complex128]


def unit_height_offsets(
    pixels: FloatArray, camera: CameraModel, roll_rad: float, pitch_rad: float
) -> ComplexArray:
    """Floor offsets q = x + iy (N,) at unit height in the heading frame; NaN above the horizon.

    `pixels` (N, 2) are undistorted pixel coordinates (the pinhole of `camera`).
    """
    to_heading = tilt_rotation(roll_rad, pitch_rad) @ CAMERA_TO_BODY
    # The camera ray (x, y, 1) of each pixel, turned into the heading frame.
    x = (pixels[:, 0] - camera.cx_px) / camera.fx_px
    y = (pixels[:, 1] - camera.cy_px) / camera.fy_px
    rays = to_heading[:, 0, None] * x + to_heading[:, 1, None] * y + to_heading[:, 2, None]
    down = rays[2] < -1e-9
    depth = np.where(down, -rays[2], 1.0)
    offsets: ComplexArray = np.where(down, (rays[0] + 1j * rays[1]) / depth, np.nan)
    return offsets


@dataclass(frozen=True)
class PlanarFit:
    """c, yaw and h of P = c + h e^{i yaw} q, and the fit's RMS residual on the floor."""

    centre_m: complex
    yaw_rad: float
    altitude_m: float
    rms_residual_m: float


def fit_pose(
    room_m: Sequence[complex], offsets: Sequence[complex], altitude_m: float | None
) -> PlanarFit | None:
    """Least-squares c, yaw (and h when `altitude_m` is None); None for a degenerate set.

    A handful of points per call, so plain complex arithmetic beats array calls here.
    """
    count = len(room_m)
    if count < 2 or len(offsets) != count:
        return None
    room_mean = sum(room_m) / count
    offset_mean = sum(offsets) / count
    correlation = 0j
    spread = 0.0
    for p, q in zip(room_m, offsets, strict=True):
        dq = q - offset_mean
        correlation += dq.conjugate() * (p - room_mean)
        spread += dq.real * dq.real + dq.imag * dq.imag
    if spread <= 0 or correlation == 0:
        return None
    yaw = cmath.phase(correlation)
    scale = abs(correlation) / spread if altitude_m is None else altitude_m
    similarity = cmath.rect(scale, yaw)
    centre = room_mean - similarity * offset_mean
    squared = sum(
        abs(centre + similarity * q - p) ** 2 for p, q in zip(room_m, offsets, strict=True)
    )
    return PlanarFit(
        centre_m=centre, yaw_rad=yaw, altitude_m=scale, rms_residual_m=math.sqrt(squared / count)
    )
