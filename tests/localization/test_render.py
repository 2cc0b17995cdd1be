"""The renderer: the floor seen from a pose, checked pixel by pixel against the geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.localization.camera import CameraModel
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.render import FloorShading, render_camera_view
from groundstation.types import Pose

FLOOR = FloorPattern()
SHADING = FloorShading()


def truth(camera: CameraModel, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """The grey each pixel centre's ray meets (from the geometry), and where that is sure.

    Sure: the pixel's footprint and the renderer's filter lie within one region (rays up to
    1.5 px away meet the same grey).
    """
    cols, rows = np.meshgrid(np.arange(camera.width_px), np.arange(camera.height_px))
    pixels = np.column_stack([cols.ravel(), rows.ravel()]).astype(float)
    grey = np.full(len(pixels), float(SHADING.floor_grey))
    offsets = [(0, 0)] + [(du, dv) for du in (-1.5, 0, 1.5) for dv in (-1.5, 0, 1.5)]
    levels = []
    for du, dv in offsets:
        points = camera.pixel_to_floor(pixels + np.array([du, dv]), pose)
        levels.append(_grey_at(points))
    stack = np.stack(levels)
    sure = (stack == stack[0]).all(axis=0)
    grey = stack[0]
    shape = (camera.height_px, camera.width_px)
    return grey.reshape(shape), sure.reshape(shape)


def _grey_at(points: np.ndarray) -> np.ndarray:
    """The printed grey at floor points (N, 2): bare floor, paper or ink."""
    grey = np.full(len(points), float(SHADING.floor_grey))
    finite = np.isfinite(points).all(axis=1)
    safe = np.where(finite[:, None], points, -1e3)
    i = np.rint(safe[:, 0] / FLOOR.spacing_m).astype(int)
    j = np.rint(safe[:, 1] / FLOOR.spacing_m).astype(int)
    u, v = safe[:, 0] - i * FLOOR.spacing_m, safe[:, 1] - j * FLOOR.spacing_m
    half = FLOOR.tile_side_m / 2
    on_tile = finite & (np.abs(u) <= half) & (np.abs(v) <= half)
    for code in FLOOR.codes:
        here = on_tile & (i == code[0]) & (j == code[1])
        if not here.any():
            continue
        black = np.zeros(len(points), dtype=bool)
        for u0, v0, u1, v1 in FLOOR.black_rectangles_m(*code):
            black |= (u >= u0) & (u <= u1) & (v >= v0) & (v <= v1)
        grey[here] = np.where(black[here], SHADING.ink_grey, SHADING.paper_grey)
    return grey


@pytest.mark.parametrize(
    ("camera", "pose"),
    [
        (CameraModel(), Pose(1.1, 0.9, 1.2, roll_rad=0.1, pitch_rad=-0.15, yaw_rad=0.6)),
        (CameraModel(), Pose(-0.1, 3.6, 0.8, yaw_rad=-2.9)),  # the floor's corner: bare floor
        (
            CameraModel(distortion=(-0.2, 0.05, 0.0, 0.0, 0.0)),
            Pose(2.0, 1.6, 1.0, roll_rad=-0.2, yaw_rad=1.0),
        ),
    ],
)
def test_every_sure_pixel_shows_the_geometry(camera: CameraModel, pose: Pose) -> None:
    image = render_camera_view(pose, camera, FLOOR)
    assert image.shape == (camera.height_px, camera.width_px) and image.dtype == np.uint8
    expected, sure = truth(camera, pose)
    assert sure.mean() > 0.7
    difference = np.abs(image.astype(float) - expected)[sure]
    assert difference.max() <= 3.0


def test_outside_the_printed_floor_is_bare_floor() -> None:
    image = render_camera_view(Pose(10.0, 10.0, 1.2), CameraModel(), FLOOR)
    assert (image == SHADING.floor_grey).all()


def test_camera_on_or_below_the_floor_sees_bare_floor() -> None:
    assert (render_camera_view(Pose(1.0, 1.0, 0.0), CameraModel(), FLOOR) == 176).all()


def test_horizon_in_view_has_no_mirrored_floor() -> None:
    pose = Pose(1.0, 1.0, 1.0, pitch_rad=math.radians(75))
    image = render_camera_view(pose, CameraModel(), FLOOR)
    expected, sure = truth(CameraModel(), pose)
    above = ~np.isfinite(CameraModel().pixel_to_floor(np.array([[160.0, 0.0]]), pose)).all()
    assert above  # the top row looks above the horizon ...
    assert (image[:5] == SHADING.floor_grey).all()  # ... and shows plain floor
    # Seen this obliquely a pixel covers centimetres of floor, so edges blend over more than
    # the 1.5 px that `truth` checks; nearly every sure pixel still matches.
    close = np.abs(image.astype(float) - expected)[sure] <= 3.0
    assert close.mean() > 0.99


def test_non_finite_pose_is_refused() -> None:
    with pytest.raises(ValueError, match="not finite"):
        render_camera_view(Pose(float("nan"), 0, 1.0), CameraModel(), FLOOR)
