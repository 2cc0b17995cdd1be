"""The bottom camera: the floor's tiles rendered from the true pose, with a real camera's faults.

The picture is the localization core's own renderer (`render_camera_view`, the same source of
truth as the printed sheet), seen through its `CameraModel`, from the TRUE pose including the
tilt of an accelerating drone. Then, through the localization core's `degrade`, in the order
light meets a sensor:

1. blur (defocus, Gaussian, `sigma_px`),
2. exposure: gain(t) = 1 + amplitude sin(2 pi t / period_s) on the grey levels,
3. sensor noise: additive Gaussian, `std_grey` grey levels,

each switched on or off by its own table. A dropped frame (probability `rate`) is never
rendered. Draws come from the camera's own random stream, so the camera never changes the
trajectory.

A frame is rendered when its image is first read, from the pose it was captured at: at 30 Hz
the camera outruns a 15 Hz reader, and a frame overwritten unread costs no rendering. Only
sensor noise draws from the stream per frame, so a noisy frame is rendered at capture: the
draws stay in capture order, and a seed keeps giving the same images.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import cv2
import numpy as np

from groundstation.localization.camera import CameraModel
from groundstation.localization.imaging import Imperfections, degrade
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.render import render_camera_view
from groundstation.types import Pose
from sim_bridge.config import CameraParams

NO_EFFECTS = Imperfections()


class Frame:
    """One grey frame (H x W, uint8) and its capture time on the vehicle clock. `pixels` is
    the image or what renders it: the first read of `image` renders, and the image is kept."""

    __slots__ = ("_pixels", "index", "t_s")

    def __init__(self, t_s: float, index: int,
                 pixels: np.ndarray | Callable[[], np.ndarray]) -> None:
        self.t_s = t_s
        self.index = index
        self._pixels = pixels

    @property
    def image(self) -> np.ndarray:
        if callable(self._pixels):  # two readers at once render the same pixels twice
            self._pixels = self._pixels()
        return self._pixels


class BottomCamera:
    """Captures frames on request; counts what it drops and what it renders."""

    def __init__(
        self,
        params: CameraParams,
        rng: np.random.Generator,
        floor: FloorPattern | None = None,
        model: CameraModel | None = None,
    ) -> None:
        self.params = params
        self.floor = floor if floor is not None else FloorPattern()
        self.model = model if model is not None else CameraModel()
        self._rng = rng
        self.captured = 0
        self.dropped = 0
        self.rendered = 0  # frames whose image was read (a captured frame is rendered lazily)

    def capture(self, t_s: float, pose: Pose) -> Frame | None:
        """The frame at t_s from `pose`, or None when this one is dropped."""
        p = self.params
        index = self.captured + self.dropped
        if p.drops.enabled and self._rng.random() < p.drops.rate:
            self.dropped += 1
            return None
        gain = 1.0
        if p.exposure.enabled:
            gain += p.exposure.amplitude * math.sin(math.tau * t_s / p.exposure.period_s)
        effects = Imperfections(
            blur_sigma_px=p.blur.sigma_px if p.blur.enabled else 0.0,
            gain=gain,
            noise_sigma_grey=p.noise.std_grey if p.noise.enabled else 0.0,
        )
        self.captured += 1
        render = functools.partial(self._render, pose, effects)
        # Noise draws from the stream: such a frame is rendered now, in capture order.
        return Frame(t_s, index, render() if effects.noise_sigma_grey > 0 else render)

    def _render(self, pose: Pose, effects: Imperfections) -> np.ndarray:
        self.rendered += 1
        image = render_camera_view(pose, self.model, self.floor)
        if effects != NO_EFFECTS:  # degrade() of none is the identity, at ~0.25 ms a frame
            image = degrade(image, effects, self._rng)
        return image


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    """JPEG bytes of a grey image."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return bytes(buf.tobytes())
