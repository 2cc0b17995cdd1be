"""The camera model: the documented pixel conventions, the attitude's signs, the inverse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.config import FieldError
from groundstation.localization.camera import CameraModel, body_to_room
from groundstation.types import Pose

CAMERA = CameraModel()


def test_level_drone_sees_ahead_up_and_left_to_the_left() -> None:
    # A floor point f ahead and l to the left of a level drone at height h appears at
    # u = cx - fx l / h and v = cy - fy f / h, whatever the heading.
    h, ahead, left_m = 1.2, 0.3, -0.2
    for yaw in (0.0, 0.7, -2.5):
        pose = Pose(1.0, 2.0, h, yaw_rad=yaw)
        forward = np.array([math.cos(yaw), math.sin(yaw)])
        left = np.array([-math.sin(yaw), math.cos(yaw)])
        point = np.array([1.0, 2.0]) + ahead * forward + left_m * left
        pixel = CAMERA.project(np.array([[*point, 0.0]]), pose)[0]
        assert pixel == pytest.approx([160 - 320 * left_m / h, 120 - 320 * ahead / h])


def test_attitude_signs() -> None:
    tilt = math.radians(10)
    # Roll positive: right side down. Pitch positive: nose up.
    assert (body_to_room(tilt, 0, 0) @ [0, 1, 0])[2] > 0  # the left side rises
    assert (body_to_room(0, tilt, 0) @ [1, 0, 0])[2] > 0  # the nose rises
    # The optical axis follows: it looks ahead when the nose is up, left when rolled right.
    centre = np.array([[160.0, 120.0]])
    ahead = CAMERA.pixel_to_floor(centre, Pose(0, 0, 1.0, pitch_rad=tilt))[0]
    assert ahead == pytest.approx([math.tan(tilt), 0.0])
    left = CAMERA.pixel_to_floor(centre, Pose(0, 0, 1.0, roll_rad=tilt))[0]
    assert left == pytest.approx([0.0, math.tan(tilt)])


@pytest.mark.parametrize(
    "camera",
    [CAMERA, CameraModel(fx_px=300, fy_px=310, cx_px=158.5, cy_px=121.0,
                         distortion=(-0.25, 0.08, 0.001, -0.002, -0.01))],
)
def test_pixel_to_floor_inverts_project(camera: CameraModel) -> None:
    rng = np.random.default_rng(4)
    pose = Pose(0.4, -0.3, 1.3, roll_rad=0.15, pitch_rad=-0.1, yaw_rad=2.0)
    pixels = rng.uniform([5, 5], [315, 235], size=(50, 2))
    floor = camera.pixel_to_floor(pixels, pose)
    again = camera.project(np.column_stack([floor, np.zeros(len(floor))]), pose)
    assert again == pytest.approx(pixels, abs=1e-6)


def test_points_behind_the_camera_and_rays_above_the_horizon_are_nan() -> None:
    pose = Pose(0, 0, 1.0, pitch_rad=math.radians(80))
    assert np.isnan(CAMERA.project(np.array([[0.0, 0.0, 2.0]]), pose)).all()
    floor = CAMERA.pixel_to_floor(np.array([[160.0, 0.0], [160.0, 239.0]]), pose)
    assert np.isnan(floor[0]).all() and np.isfinite(floor[1]).all()
    assert np.isnan(CAMERA.pixel_to_floor(np.array([[160.0, 120.0]]), Pose(0, 0, -1.0))).all()


def test_bad_intrinsics_name_the_key() -> None:
    with pytest.raises(FieldError) as raised:
        CameraModel(fx_px=0)
    assert raised.value.key == "fx_px"
    with pytest.raises(FieldError) as raised:
        CameraModel(distortion=(0.0, float("inf"), 0.0, 0.0, 0.0))
    assert raised.value.key == "distortion"
