"""The bottom camera: intrinsics, distortion, and the room <-> pixel geometry for a pose.

Frames (docs/localization.md): the room frame has z up; the body frame is x forward, y left,
z up; roll is positive right side down, pitch positive nose up, and the body-to-room rotation
is yaw, then pitch, then roll (MAVLink ATTITUDE's convention, written in these axes):

    R_body_to_room = Rz(yaw) @ Ry(-pitch) @ Rx(roll)

The camera looks down along body -z; image right (column u) is the drone's right and image
up (decreasing row v) its forward axis. Pixel centres are at integer coordinates (OpenCV's
convention), so (cx, cy) is the principal point in those coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np
from numpy.typing import NDArray

from groundstation.config import require
from groundstation.types import Pose

FloatArray = NDArray[np.float64]
_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)

CAMERA_TO_BODY: FloatArray = np.array(
    [
        [0.0, -1.0, 0.0],  # camera x (image right)  = body -y
        [-1.0, 0.0, 0.0],  # camera y (image down)   = body -x
        [0.0, 0.0, -1.0],  # camera z (optical axis) = body -z
    ]
).T  # columns are the camera axes written in body coordinates
"""Rotation taking camera-frame vectors (OpenCV: x right, y down, z forward) to the body."""


def rotation_x(angle_rad: float) -> FloatArray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle_rad: float) -> FloatArray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_z(angle_rad: float) -> FloatArray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tilt_rotation(roll_rad: float, pitch_rad: float) -> FloatArray:
    """Body-to-heading rotation: the attitude without its yaw, Ry(-pitch) @ Rx(roll)."""
    return rotation_y(-pitch_rad) @ rotation_x(roll_rad)


def body_to_room(roll_rad: float, pitch_rad: float, yaw_rad: float) -> FloatArray:
    """Body-to-room rotation: yaw, then pitch, then roll (aerospace order)."""
    return rotation_z(yaw_rad) @ tilt_rotation(roll_rad, pitch_rad)


def camera_to_room(pose: Pose) -> FloatArray:
    """Rotation taking camera-frame vectors to the room frame for `pose`."""
    return body_to_room(pose.roll_rad, pose.pitch_rad, pose.yaw_rad) @ CAMERA_TO_BODY


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera with OpenCV's (k1, k2, p1, p2, k3) distortion; AR.Drone 2.0 defaults."""

    width_px: int = 320
    height_px: int = 240
    fx_px: float = 320.0
    fy_px: float = 320.0
    cx_px: float = 160.0
    cy_px: float = 120.0
    distortion: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
    """OpenCV's radial-tangential coefficients (k1, k2, p1, p2, k3), from calibration."""
    frame_rate_hz: float = 60.0

    def __post_init__(self) -> None:
        require(self.width_px >= 1, "width_px", "must be at least 1")
        require(self.height_px >= 1, "height_px", "must be at least 1")
        for name in ("fx_px", "fy_px", "frame_rate_hz"):
            value = getattr(self, name)
            require(math.isfinite(value) and value > 0, name, "must be positive")
        for name in ("cx_px", "cy_px"):
            require(math.isfinite(getattr(self, name)), name, "must be finite")
        require(
            # A calibrated lens's coefficients are of order 1; |k| > 100 is a typo.
            len(self.distortion) == 5 and all(abs(k) <= 100 for k in self.distortion),
            "distortion",
            "must be five numbers (k1, k2, p1, p2, k3) within +-100",
        )

    @property
    def intrinsic_matrix(self) -> FloatArray:
        """K, mapping camera-frame directions to homogeneous pixels."""
        return np.array(
            [[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]]
        )

    @property
    def has_distortion(self) -> bool:
        return any(k != 0.0 for k in self.distortion)

    def project(self, points_room: FloatArray, pose: Pose) -> FloatArray:
        """Pixels (N, 2) of room points (N, 3) seen from `pose`; NaN for points behind."""
        points = np.asarray(points_room, dtype=np.float64).reshape(-1, 3)
        centre = np.array([pose.x_m, pose.y_m, pose.z_m])
        in_camera = (points - centre) @ camera_to_room(pose)  # rows: R^T (p - c)
        depth = in_camera[:, 2]
        pixels = np.full((len(points), 2), np.nan)
        ahead = depth > 1e-9
        if not ahead.any():
            return pixels
        if self.has_distortion:
            projected, _ = cv2.projectPoints(
                in_camera[ahead].reshape(-1, 1, 3),
                np.zeros(3),
                np.zeros(3),
                self.intrinsic_matrix,
                np.asarray(self.distortion),
            )
            pixels[ahead] = projected.reshape(-1, 2)
        else:
            normalised = in_camera[ahead, :2] / depth[ahead, None]
            pixels[ahead, 0] = self.cx_px + self.fx_px * normalised[:, 0]
            pixels[ahead, 1] = self.cy_px + self.fy_px * normalised[:, 1]
        return pixels

    def normalised_rays(self, pixels: FloatArray) -> FloatArray:
        """Camera-frame ray directions (N, 3) with z = 1 for pixels (N, 2), undistorted."""
        pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        if self.has_distortion:
            undistorted = cv2.undistortPoints(
                pts.reshape(-1, 1, 2),
                self.intrinsic_matrix,
                np.asarray(self.distortion),
                R=None,
                P=None,
                criteria=_UNDISTORT_CRITERIA,
            ).reshape(-1, 2)
        else:
            undistorted = np.column_stack(
                ((pts[:, 0] - self.cx_px) / self.fx_px, (pts[:, 1] - self.cy_px) / self.fy_px)
            )
        return np.column_stack((undistorted, np.ones(len(pts))))

    def pixel_to_floor(self, pixels: FloatArray, pose: Pose) -> FloatArray:
        """Room (x, y) (N, 2) where each pixel's ray meets the floor z = 0; NaN if it never does."""
        rays_room = self.normalised_rays(pixels) @ camera_to_room(pose).T
        floor = np.full((len(rays_room), 2), np.nan)
        down = rays_room[:, 2] < -1e-12
        if pose.z_m <= 0:
            return floor
        scale = pose.z_m / -rays_room[down, 2]
        floor[down, 0] = pose.x_m + scale * rays_room[down, 0]
        floor[down, 1] = pose.y_m + scale * rays_room[down, 1]
        return floor

    @cached_property
    def undistortion_maps(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """cv2.remap maps turning a raw image into the same camera without distortion."""
        map_x, map_y = cv2.initUndistortRectifyMap(
            self.intrinsic_matrix,
            np.asarray(self.distortion),
            None,
            self.intrinsic_matrix,
            (self.width_px, self.height_px),
            cv2.CV_32FC1,
        )
        return map_x, map_y
