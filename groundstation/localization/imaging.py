"""What a real bottom camera does to the floor's image: blur, uneven light, gamma, noise, JPEG.

Pure functions on uint8 grey images, with the randomness drawn from a generator the caller
seeds, so rendered test frames look like camera frames and stay reproducible.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from groundstation.localization.grey_input import GreyImage


@dataclass(frozen=True)
class Imperfections:
    """One frame's camera imperfections (all off by default)."""

    blur_sigma_px: float = 0.0
    """Gaussian defocus / motion blur."""
    light_gradient: float = 0.0
    """Relative brightness change across the image (0.5: one side half as bright)."""
    light_direction_rad: float = 0.0
    """Direction in the image towards which the light falls off."""
    gain: float = 1.0
    """Exposure: every grey level times this (an auto-exposure swing)."""
    gamma: float = 1.0
    """Output = 255 * (input / 255) ** gamma."""
    noise_sigma_grey: float = 0.0
    """Additive Gaussian sensor noise."""
    jpeg_quality: int | None = None
    """JPEG round trip at this quality (cv2.imencode / imdecode), None for none."""


def degrade(image: GreyImage, effects: Imperfections, rng: np.random.Generator) -> GreyImage:
    """`image` as a camera with `effects` would deliver it (blur, light, gain, gamma, noise,
    JPEG), in the order light meets the sensor."""
    out = image.astype(np.float32)
    if effects.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), effects.blur_sigma_px)
    if effects.light_gradient != 0:
        height, width = out.shape
        rows, cols = np.mgrid[0:height, 0:width].astype(np.float32)
        along = (
            (cols - width / 2) * math.cos(effects.light_direction_rad)
            + (rows - height / 2) * math.sin(effects.light_direction_rad)
        ) / math.hypot(width, height)
        out *= 1.0 - effects.light_gradient * (along + 0.5)
    if effects.gain != 1.0:
        out *= effects.gain
    if effects.gamma != 1.0:
        out = 255.0 * np.power(np.clip(out, 0, 255) / 255.0, effects.gamma)
    if effects.noise_sigma_grey > 0:
        out += rng.normal(0.0, effects.noise_sigma_grey, out.shape).astype(np.float32)
    result = np.clip(np.rint(out), 0, 255).astype(np.uint8)
    if effects.jpeg_quality is not None:
        ok, encoded = cv2.imencode(".jpg", result, [cv2.IMWRITE_JPEG_QUALITY, effects.jpeg_quality])
        if not ok:
            raise ValueError(f"JPEG encoding failed at quality {effects.jpeg_quality}")
        result = cv2.imdecode(encoded, cv2.IMREAD_GRAYSCALE)
    return result


def random_imperfections(rng: np.random.Generator) -> Imperfections:
    """A draw of the noisy test set's conditions: each effect on at a random strength."""
    return Imperfections(
        blur_sigma_px=float(rng.uniform(0.0, 1.2)),
        light_gradient=float(rng.uniform(0.0, 0.6)),
        light_direction_rad=float(rng.uniform(-math.pi, math.pi)),
        gamma=float(rng.uniform(0.6, 1.6)),
        noise_sigma_grey=float(rng.uniform(0.0, 10.0)),
        jpeg_quality=int(rng.integers(35, 95)) if rng.random() < 0.7 else None,
    )
