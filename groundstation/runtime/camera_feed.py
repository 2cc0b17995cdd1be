"""The bottom camera for a watcher: a JPEG of the frame the localization read, at a bounded
rate, with the outlines of the floor tiles in it (docs/zenoh-schema.md, `camera`).

    feed = camera_feed(setup.localization, rate_hz=2.0)
    shot = feed.shoot(frame, fix, telemetry)   # in the localization worker's thread

`shoot` encodes, so it runs where the frame was read (the worker thread in real time),
never on the event loop. The tiles are those whole in the image at the fix's pose, each
marked read when the detector read and accepted its code in this frame (`Fix.tiles_read`),
so a watcher sees which tiles the fix rests on and which it missed or refused. Their
outlines are in the raw image's pixels: the same lens distortion as the JPEG, so a page
draws them as is.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from groundstation.localization.camera import CameraModel
from groundstation.localization.fix import Fix
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.settings import LocalizationConfig
from groundstation.types import CameraFrame, Pose, Telemetry

JPEG_QUALITY = 80  # a 320 x 240 grey frame in about 10 KB: a watcher's picture, not a record

Corners = tuple[tuple[float, float], ...]
"""A tile's four frame corners in pixels (u right, v down), counter-clockwise on the floor."""


class ShotTile(NamedTuple):
    """A floor tile in a shot."""

    code: tuple[int, int]
    corners_px: Corners
    read: bool  # the detector read and accepted this tile's code in the frame


@dataclass(frozen=True, slots=True)
class CameraShot:
    """One frame as JPEG, the fix read from it and the tiles in it."""

    capture_time_s: float  # the runtime's clock
    sequence: int
    width_px: int
    height_px: int
    jpeg: bytes
    jpeg_base64: str  # the same, for a JSON payload: encoded here, in the thread
    fix: Fix | None
    tiles: tuple[ShotTile, ...]


Record = Callable[[float, CameraShot], None]
"""Takes a shot and its flight time (s since the flight's start)."""


class CameraFeed:
    """Shoots at most one frame every `1 / rate_hz` s of capture time."""

    def __init__(self, camera: CameraModel, floor: FloorPattern, rate_hz: float, *,
                 record: Record | None = None) -> None:
        self.camera = camera
        self.period_s = 1.0 / rate_hz
        self.record = record  # also given every shot (flight.mcap), on the event loop
        self._next_s = -math.inf
        half = floor.tile_side_m / 2
        square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        self._codes = floor.codes
        centres = np.array([floor.tile_centre_m(i, j) for i, j in self._codes])
        corners = (centres[:, None, :] + square[None]).reshape(-1, 2)
        self._corners_m = np.column_stack([corners, np.zeros(len(corners))])

    def due(self, capture_time_s: float) -> bool:
        return capture_time_s >= self._next_s

    def shoot(self, frame: CameraFrame, fix: Fix | None,
              telemetry: Telemetry | None) -> CameraShot | None:
        """The frame as a shot when one is due (None otherwise, or for a broken frame)."""
        if not self.due(frame.capture_time_s):
            return None
        image = frame.image
        if image is None:
            return None
        encoded, jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if not encoded:
            return None
        # On the rate's grid, not a period after this frame: frames come on their own clock,
        # and waiting a whole period after each would lower the rate by up to one frame's.
        # A grid fallen behind (no frames, the first one) starts again from this frame.
        grid_s = self._next_s + self.period_s
        self._next_s = grid_s if grid_s > frame.capture_time_s else (
            frame.capture_time_s + self.period_s)
        data = jpeg.tobytes()
        return CameraShot(frame.capture_time_s, frame.sequence, int(image.shape[1]),
                          int(image.shape[0]), data, base64.b64encode(data).decode("ascii"), fix,
                          () if fix is None else self._tiles(fix, telemetry))

    def _tiles(self, fix: Fix, telemetry: Telemetry | None) -> tuple[ShotTile, ...]:
        roll, pitch = ((telemetry.roll_rad, telemetry.pitch_rad) if telemetry is not None
                       else (0.0, 0.0))
        pose = Pose(fix.x_m, fix.y_m, fix.altitude_m, roll, pitch, fix.yaw_rad)
        pixels = self.camera.project(self._corners_m, pose).reshape(len(self._codes), 4, 2)
        w, h = self.camera.width_px, self.camera.height_px
        with np.errstate(invalid="ignore"):  # NaN: a corner behind the camera
            inside = ((pixels[..., 0] >= 0) & (pixels[..., 0] <= w - 1)
                      & (pixels[..., 1] >= 0) & (pixels[..., 1] <= h - 1)).all(axis=1)
        read = np.array([code in fix.tiles_read for code in self._codes])
        # A tile read at the image's edge may land a fraction of a pixel outside at the fitted
        # pose: it is drawn all the same.
        drawn = np.flatnonzero(inside | (read & np.isfinite(pixels).all(axis=(1, 2))))
        return tuple(ShotTile(self._codes[k], tuple((round(float(u), 1), round(float(v), 1))
                                                    for u, v in pixels[k]), bool(read[k]))
                     for k in drawn)


def camera_feed(localization: LocalizationConfig, rate_hz: float, *,
                record: Record | None = None) -> CameraFeed | None:
    """The feed of `[runtime.zenoh] camera_rate_hz`; None when it is 0 (off)."""
    if rate_hz <= 0:
        return None
    return CameraFeed(localization.camera, localization.pattern, rate_hz, record=record)
