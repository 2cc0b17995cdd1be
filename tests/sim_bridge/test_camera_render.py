"""The camera's fast path renders the same frames as the slow one, pixel for pixel.

The fast path (`BottomCamera.capture`) reuses the inverted intrinsics and texture transforms
between frames and skips `degrade` when no effect is on; the slow path is the plain chain:
the homography built from fresh `np.linalg.inv` each frame, `cv2.warpPerspective` of the
same texture level, the box filter down, then `degrade` always. Both are deterministic
integer pipelines on the same inputs, so the frames must be equal exactly, and the camera's
random stream must be left where the slow path leaves it (the next frames depend on it).
A frame is rendered when first read, except a noisy one (its draws keep capture order).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from groundstation.config import build
from groundstation.localization import render
from groundstation.localization.camera import CameraModel, camera_to_room
from groundstation.localization.imaging import Imperfections, degrade
from groundstation.localization.pattern import FloorPattern
from groundstation.types import Pose
from sim_bridge.camera import BottomCamera
from sim_bridge.config import CameraParams

POSES = (
    Pose(1.13, 0.87, 1.2, 0.0, 0.0, 0.4),  # level hover
    Pose(2.61, 1.92, 1.15, 0.06, -0.04, -2.7),  # tilted, accelerating
    Pose(0.30, 3.10, 0.35, -0.02, 0.03, 1.9),  # low, near the printed area's edge
    Pose(1.90, 2.20, 2.40, 0.01, 0.02, 3.1),  # high: a coarser texture level
)
SEED = 7


def _slow_render(pose: Pose, camera: CameraModel, floor: FloorPattern) -> np.ndarray:
    """The warp with every matrix inverted afresh, as each frame was rendered before."""
    shade = render.FloorShading()
    rotation = camera_to_room(pose)
    corners = np.array([[0, 0, 1], [camera.width_px, 0, 1], [0, camera.height_px, 1],
                        [camera.width_px, camera.height_px, 1], [camera.cx_px, camera.cy_px, 1]])
    rays = corners @ np.linalg.inv(camera.intrinsic_matrix).T @ rotation.T
    down = -rays[:, 2] / np.linalg.norm(rays, axis=1)
    footprint_m = pose.z_m / down.max() / (max(camera.fx_px, camera.fy_px) * render.SUPERSAMPLING)
    texture = render.floor_texture(floor, shade.finest_texel_m
                                   * 2 ** render._level_for(footprint_m, shade.finest_texel_m))
    k = render.SUPERSAMPLING
    matrix = camera.intrinsic_matrix.copy()
    matrix[:2, :] *= k
    matrix[:2, 2] += (k - 1) / 2
    ray_to_floor = np.array([[pose.z_m, 0.0, -pose.x_m], [0.0, pose.z_m, -pose.y_m],
                             [0.0, 0.0, -1.0]])
    pixel_to_texel = (np.linalg.inv(texture.texel_to_room) @ ray_to_floor @ rotation
                      @ np.linalg.inv(matrix))
    fine = cv2.warpPerspective(texture.image, pixel_to_texel,
                               (camera.width_px * k, camera.height_px * k),
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=shade.floor_grey)
    return np.asarray(cv2.resize(fine, (camera.width_px, camera.height_px),
                                 interpolation=cv2.INTER_AREA))


@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noisy"])
def test_fast_frames_equal_the_slow_path_and_leave_the_stream_alike(noise: bool) -> None:
    params = build(CameraParams, {"noise": {"enabled": noise}}, source="test",
                   where="sim.camera")
    rng = np.random.default_rng(SEED)
    camera = BottomCamera(params, rng)
    slow_rng = np.random.default_rng(SEED)
    effects = Imperfections(noise_sigma_grey=params.noise.std_grey if noise else 0.0)
    for k, pose in enumerate(POSES):
        frame = camera.capture(k / params.frame_rate_hz, pose)
        assert frame is not None
        slow = degrade(_slow_render(pose, camera.model, camera.floor), effects, slow_rng)
        assert frame.image.dtype == slow.dtype and frame.image.shape == slow.shape
        differ = np.count_nonzero(frame.image != slow)
        assert differ == 0, f"pose {k}: {differ} pixels differ"
    assert rng.random() == slow_rng.random()


def test_a_frame_is_rendered_when_first_read_and_a_noisy_one_at_capture() -> None:
    clean = BottomCamera(CameraParams(), np.random.default_rng(SEED))
    frames = [clean.capture(k / 30, pose) for k, pose in enumerate(POSES)]
    assert clean.rendered == 0  # overwritten unread, a frame costs no rendering
    last = frames[-1]
    assert last is not None
    assert np.array_equal(last.image, _slow_render(POSES[-1], clean.model, clean.floor))
    assert last.image is last.image and clean.rendered == 1
    noisy = BottomCamera(build(CameraParams, {"noise": {"enabled": True}}, source="test",
                               where="sim.camera"), np.random.default_rng(SEED))
    noisy.capture(0.0, POSES[0])
    assert noisy.rendered == 1  # its noise is drawn in capture order
