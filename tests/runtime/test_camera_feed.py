"""The camera feed draws the tiles the detector read apart from those it did not: a watcher
sees which tiles a fix rests on (docs/zenoh-schema.md, `camera`)."""

from __future__ import annotations

import cv2
import numpy as np

from groundstation.localization.localizer import Localizer
from groundstation.localization.render import FloorShading, render_camera_view
from groundstation.runtime.camera_feed import CameraFeed
from groundstation.types import CameraFrame, Pose
from tests.localization.frames import CAMERA, FLOOR

POSE = Pose(1.25, 1.25, 1.6, yaw_rad=0.2)  # sees (2, 2), (3, 2), (2, 3) and (3, 3) whole
COVERED = (3, 3)


def _covered(image: np.ndarray, code: tuple[int, int]) -> np.ndarray:
    """The frame with one tile under a sheet of the floor's grey (a bag left on it)."""
    x, y = FLOOR.tile_centre_m(*code)
    half = FLOOR.tile_side_m / 2 + 0.02
    corners_m = np.array([[x - half, y - half, 0.0], [x + half, y - half, 0.0],
                          [x + half, y + half, 0.0], [x - half, y + half, 0.0]])
    polygon = np.round(CAMERA.project(corners_m, POSE)).astype(np.int32)
    covered = image.copy()
    cv2.fillPoly(covered, [polygon], FloorShading().floor_grey)
    return covered


def test_a_covered_tile_in_view_is_drawn_as_not_read_and_the_read_ones_as_read() -> None:
    image = _covered(render_camera_view(POSE, CAMERA, FLOOR), COVERED)
    fix = Localizer(FLOOR, CAMERA).locate(image, altitude_m=POSE.z_m)
    assert fix is not None and set(fix.tiles_read) == {(2, 2), (3, 2), (2, 3)}
    assert fix.tile == fix.tiles_read[0] and fix.tiles_seen == 3

    shot = CameraFeed(CAMERA, FLOOR, 2.0).shoot(CameraFrame(image, 0.0, 0.0, 1), fix, None)

    assert shot is not None
    drawn = {tile.code: tile.read for tile in shot.tiles}
    assert drawn == {(2, 2): True, (3, 2): True, (2, 3): True, COVERED: False}
    for tile in shot.tiles:  # each outline lies on its tile in the picture
        u, v = np.mean(tile.corners_px, axis=0)
        x, y = FLOOR.tile_centre_m(*tile.code)
        centre_px = CAMERA.project(np.array([[x, y, 0.0]]), POSE)[0]
        assert np.hypot(u - centre_px[0], v - centre_px[1]) < 2.0
