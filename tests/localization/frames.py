"""Seeded test frames: random poses over the floor, rendered, optionally made camera-like."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from groundstation.localization.camera import CameraModel
from groundstation.localization.fix import Fix
from groundstation.localization.imaging import Imperfections, degrade, random_imperfections
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.render import FloorShading, render_camera_view
from groundstation.localization.visibility import whole_tiles_in_view
from groundstation.types import Pose, wrap_angle_rad

FLOOR = FloorPattern()
CAMERA = CameraModel()
MAX_TILT_RAD = math.radians(12.0)


@dataclass(frozen=True)
class Frame:
    pose: Pose
    image: NDArray[np.uint8]
    whole_tiles: list[tuple[int, int]]
    effects: Imperfections


def random_pose(
    rng: np.random.Generator, altitude_m: tuple[float, float] = (0.8, 1.6)
) -> Pose:
    """Anywhere over the printed floor (and a little beyond), any yaw, tilt up to 12 deg."""
    x_min, y_min, x_max, y_max = FLOOR.extent_m()
    return Pose(
        x_m=float(rng.uniform(x_min - 0.2, x_max + 0.2)),
        y_m=float(rng.uniform(y_min - 0.2, y_max + 0.2)),
        z_m=float(rng.uniform(*altitude_m)),
        roll_rad=float(rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)),
        pitch_rad=float(rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)),
        yaw_rad=float(rng.uniform(-math.pi, math.pi)),
    )


def make_frame(
    pose: Pose,
    rng: np.random.Generator,
    *,
    noisy: bool = False,
    shading: FloorShading | None = None,
) -> Frame:
    image = render_camera_view(pose, CAMERA, FLOOR, shading)
    effects = random_imperfections(rng) if noisy else Imperfections()
    if noisy:
        image = degrade(image, effects, rng)
    return Frame(pose, image, whole_tiles_in_view(pose, CAMERA, FLOOR), effects)


def position_error_m(fix: Fix, pose: Pose) -> float:
    return math.hypot(fix.x_m - pose.x_m, fix.y_m - pose.y_m)


def yaw_error_rad(fix: Fix, pose: Pose) -> float:
    return abs(wrap_angle_rad(fix.yaw_rad - pose.yaw_rad))


def is_wrong(fix: Fix, frame: Frame) -> bool:
    """A wrong code: a tile that is not in view, or a pose a code's worth away from the truth.

    In view: its white square at least (the code inside it may be read when the frame's
    outside is cut by the image's edge). Neighbouring codes are 0.5 m apart, so a misread
    code moves the fix by at least that.
    """
    visible = whole_tiles_in_view(frame.pose, CAMERA, FLOOR, margin_px=-2.0, inner=True)
    return (
        fix.tile not in visible
        or position_error_m(fix, frame.pose) > 0.10
        or yaw_error_rad(fix, frame.pose) > 0.10
    )
