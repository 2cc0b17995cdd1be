"""Rendering the floor: the one texture used by the printable sheet, the emulator and the tests.

`floor_texture` rasterises `FloorPattern.black_rectangles_m` with exact area coverage (each
texel's grey is the mean of the printed floor over its square), so a texture at any resolution
is the printed floor box-filtered. `render_camera_view` shows that floor through the camera:
the floor is a plane, so for an undistorted camera one homography maps image pixels to texture
texels exactly (one cv2.warpPerspective); a camera with distortion, or a view that reaches the
horizon, goes through cv2.remap with one ray per pixel instead. The image is rendered at twice
the resolution and box-filtered down (each pixel integrates its footprint, as a sensor does),
from a texture level whose texels are no larger than the supersampled pixel's footprint.
A floor wider than `WINDOW_TEXELS` texels at that level (a 14 m floor at 1 mm) is not
rasterised whole: the view is rendered from the window of that many texels nearest the camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from groundstation.config import require
from groundstation.localization.camera import CameraModel, FloatArray, camera_to_room
from groundstation.localization.grey_input import GreyImage
from groundstation.localization.pattern import FloorPattern
from groundstation.types import Pose

SUPERSAMPLING = 2
"""Rendered pixels per output pixel along each axis, box-filtered down."""


@dataclass(frozen=True)
class FloorShading:
    """Grey levels of the printed floor as the camera sees them, and the texture's resolution."""

    ink_grey: int = 24
    """Printed black."""
    paper_grey: int = 232
    """The tile's white paper."""
    floor_grey: int = 176
    """The bare floor between the tiles and beyond the printed area."""
    finest_texel_m: float = 0.001
    """Texel size of the finest texture level; coarser levels double it."""
    margin_m: float = 0.05
    """Bare floor kept around the printed area in the texture."""

    def __post_init__(self) -> None:
        for name in ("ink_grey", "paper_grey", "floor_grey"):
            require(0 <= getattr(self, name) <= 255, name, "must be a grey level in 0..255")
        require(
            math.isfinite(self.finest_texel_m) and self.finest_texel_m > 0,
            "finest_texel_m",
            "must be positive",
        )
        require(math.isfinite(self.margin_m) and self.margin_m >= 0, "margin_m", "must be >= 0")


@dataclass(frozen=True)
class FloorTexture:
    """A grey image of the floor seen from above: +x to the right, +y up (row 0 at max y)."""

    image: GreyImage
    texel_m: float
    x0_m: float
    """Room x of the centre of column 0."""
    y0_m: float
    """Room y of the centre of row 0."""

    @property
    def texel_to_room(self) -> FloatArray:
        """Homography from texel (column, row) to room floor (x, y)."""
        return np.array(
            [[self.texel_m, 0.0, self.x0_m], [0.0, -self.texel_m, self.y0_m], [0.0, 0.0, 1.0]]
        )


def _coverage_1d(lo_m: float, hi_m: float, first_centre_m: float, texel_m: float, n: int) -> (
    tuple[int, FloatArray]
):
    """Fractions of texels first..first+len covered by [lo, hi] along one axis (area coverage)."""
    start = max(0, math.floor((lo_m - first_centre_m) / texel_m + 0.5))
    stop = min(n, math.ceil((hi_m - first_centre_m) / texel_m + 0.5))
    if stop <= start:
        return 0, np.zeros(0)
    centres = first_centre_m + texel_m * np.arange(start, stop)
    overlap = np.minimum(hi_m, centres + texel_m / 2) - np.maximum(lo_m, centres - texel_m / 2)
    return start, np.clip(overlap / texel_m, 0.0, 1.0)


def _rasterise(
    floor: FloorPattern,
    tiles: list[tuple[int, int]],
    region_m: tuple[float, float, float, float],
    texel_m: float,
    shade: FloorShading,
) -> FloorTexture:
    """Tiles `tiles` of `floor` over `region_m` = (x_min, y_min, x_max, y_max), exact coverage."""
    x_min, y_min, x_max, y_max = region_m
    cols = max(1, math.ceil((x_max - x_min) / texel_m - 1e-9))
    rows = max(1, math.ceil((y_max - y_min) / texel_m - 1e-9))
    x0 = x_min + texel_m / 2
    y0 = y_max - texel_m / 2
    # grey = floor + paper_cover * (paper - floor) + ink_cover * (ink - paper): linear in the
    # coverages, so every rectangle adds its own term (one float32 layer, no per-layer copies).
    grey = np.full((rows, cols), float(shade.floor_grey), np.float32)
    half = floor.tile_side_m / 2

    def paint(weight: float, x_lo: float, y_lo: float, x_hi: float, y_hi: float) -> None:
        c0, cover_x = _coverage_1d(x_lo, x_hi, x0, texel_m, cols)
        # Rows run towards -y: row r is centred at y0 - r * texel, i.e. at -y = -y0 + r * texel.
        r0, cover_y = _coverage_1d(-y_hi, -y_lo, -y0, texel_m, rows)
        if cover_x.size and cover_y.size:
            window = grey[r0 : r0 + cover_y.size, c0 : c0 + cover_x.size]
            window += (weight * np.outer(cover_y, cover_x)).astype(np.float32)

    for i, j in tiles:
        cx, cy = floor.tile_centre_m(i, j)
        paint(shade.paper_grey - shade.floor_grey, cx - half, cy - half, cx + half, cy + half)
        for u0, v0, u1, v1 in floor.black_rectangles_m(i, j):
            paint(shade.ink_grey - shade.paper_grey, cx + u0, cy + v0, cx + u1, cy + v1)
    np.rint(grey, out=grey)  # in place: the finest level has millions of texels
    np.clip(grey, 0, 255, out=grey)
    image = grey.astype(np.uint8)
    return FloorTexture(image=image, texel_m=texel_m, x0_m=x0, y0_m=y0)


def floor_texture(
    floor: FloorPattern, texel_m: float, shading: FloorShading | None = None
) -> FloorTexture:
    """The whole floor, with `shading.margin_m` of bare floor around it, at `texel_m`."""
    shade = shading or FloorShading()
    x_min, y_min, x_max, y_max = floor.extent_m()
    m = shade.margin_m
    region = (x_min - m, y_min - m, x_max + m, y_max + m)
    return _rasterise(floor, floor.codes, region, texel_m, shade)


def tile_texture(
    floor: FloorPattern, i: int, j: int, texel_m: float, shading: FloorShading | None = None
) -> FloorTexture:
    """Tile (i, j) alone, its image exactly the outer frame square (for printing)."""
    cx, cy = floor.tile_centre_m(i, j)
    half = floor.tile_side_m / 2
    region = (cx - half, cy - half, cx + half, cy + half)
    return _rasterise(floor, [(i, j)], region, texel_m, shading or FloorShading())


@lru_cache(maxsize=32)
def _texture_level(floor: FloorPattern, shading: FloorShading, level: int) -> FloorTexture:
    return floor_texture(floor, shading.finest_texel_m * 2**level, shading)


MAX_TEXTURE_LEVEL = 6

WINDOW_TEXELS = 4096
"""Largest side of a texture rasterised at once (16 MB): 4.1 m of floor at 1 mm."""
WINDOW_STEP = WINDOW_TEXELS // 4
"""Windows start this many texels apart, so the camera is within 1/8 side of one's centre
and that window holds every floor point up to 3/8 side (1.5 m at 1 mm) from below it."""


@lru_cache(maxsize=6)
def _texture_window(
    floor: FloorPattern, shading: FloorShading, level: int, start: tuple[int, int]
) -> FloorTexture:
    """Texels start .. start + WINDOW_TEXELS of the whole floor's level (same texel grid)."""
    texel = shading.finest_texel_m * 2**level
    x_min, _, _, y_max = floor.extent_m()
    left = x_min - shading.margin_m + start[0] * texel
    top = y_max + shading.margin_m - start[1] * texel
    region = (left, top - WINDOW_TEXELS * texel, left + WINDOW_TEXELS * texel, top)
    half = floor.tile_side_m / 2
    tiles = [
        (i, j)
        for i, j in floor.codes
        if region[0] - half < i * floor.spacing_m < region[2] + half
        and region[1] - half < j * floor.spacing_m < region[3] + half
    ]
    return _rasterise(floor, tiles, region, texel, shading)


def _texture_near(
    floor: FloorPattern, shading: FloorShading, level: int, x_m: float, y_m: float
) -> FloorTexture:
    """The whole floor's texture at `level`, or, when wider than a window, the window nearest
    the room point (x_m, y_m)."""
    texel = shading.finest_texel_m * 2**level
    x_min, y_min, x_max, y_max = floor.extent_m()
    side_m = max(x_max - x_min, y_max - y_min) + 2 * shading.margin_m
    if side_m <= WINDOW_TEXELS * texel:
        return _texture_level(floor, shading, level)
    column = (x_m - (x_min - shading.margin_m)) / texel
    row = (y_max + shading.margin_m - y_m) / texel
    start = (
        WINDOW_STEP * round((column - WINDOW_TEXELS / 2) / WINDOW_STEP),
        WINDOW_STEP * round((row - WINDOW_TEXELS / 2) / WINDOW_STEP),
    )
    return _texture_window(floor, shading, level, start)


def _level_for(footprint_m: float, finest_texel_m: float) -> int:
    """The coarsest level whose texels are no larger than `footprint_m`."""
    if not footprint_m > finest_texel_m:
        return 0
    return min(MAX_TEXTURE_LEVEL, math.floor(math.log2(footprint_m / finest_texel_m)))


@lru_cache(maxsize=8)
def _supersampled(camera: CameraModel) -> tuple[FloatArray, int, int]:
    """Intrinsics and size of the supersampled image (pixel centres stay at integers)."""
    k = SUPERSAMPLING
    matrix = camera.intrinsic_matrix.copy()
    matrix[0, :] *= k
    matrix[1, :] *= k
    matrix[0, 2] += (k - 1) / 2
    matrix[1, 2] += (k - 1) / 2
    matrix.setflags(write=False)  # cached: shared by every frame
    return matrix, camera.width_px * k, camera.height_px * k


@lru_cache(maxsize=32)
def _inverse(matrix_key: bytes) -> FloatArray:
    """The inverse of a 3 x 3 matrix given by its bytes (cached: the emulator renders every
    frame with the same intrinsics and texture, and inverts nothing per frame)."""
    inverse = np.linalg.inv(np.frombuffer(matrix_key).reshape(3, 3)).astype(np.float64)
    inverse.setflags(write=False)
    return inverse


@lru_cache(maxsize=8)
def _pixel_rays(camera: CameraModel) -> FloatArray:
    """Camera-frame rays (z = 1) of every supersampled pixel, undistorted: (H*k, W*k, 3)."""
    _, width, height = _supersampled(camera)
    k = SUPERSAMPLING
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    # Supersampled pixel centres in the camera's own pixel coordinates.
    pixels = np.column_stack(((cols.ravel() - (k - 1) / 2) / k, (rows.ravel() - (k - 1) / 2) / k))
    return camera.normalised_rays(pixels).reshape(height, width, 3)


def render_camera_view(
    pose: Pose,
    camera: CameraModel,
    floor: FloorPattern,
    shading: FloorShading | None = None,
) -> GreyImage:
    """The floor seen from `pose` by `camera`: uint8 grey, shape (height_px, width_px).

    Outside the printed area the image shows bare floor (`floor_grey`), and so does any part of
    the view that never meets the floor (camera at or below it, horizon in view). Raises
    ValueError for a pose that is not finite.
    """
    shade = shading or FloorShading()
    _check_pose(pose)
    # The smallest pixel footprint in view (the nearest floor seen, at the supersampled
    # resolution) picks the texture level: no pixel is blurred, far ones of a steeply tilted
    # view may alias.
    rotation = camera_to_room(pose)
    corners = np.array([[0, 0, 1], [camera.width_px, 0, 1], [0, camera.height_px, 1],
                        [camera.width_px, camera.height_px, 1], [camera.cx_px, camera.cy_px, 1]])
    rays = corners @ _inverse(camera.intrinsic_matrix.tobytes()).T @ rotation.T
    down = -rays[:, 2] / np.linalg.norm(rays, axis=1)
    nearest_m = pose.z_m / down.max() if down.max() > 1e-6 else math.inf
    footprint_m = nearest_m / (max(camera.fx_px, camera.fy_px) * SUPERSAMPLING)
    level = _level_for(footprint_m, shade.finest_texel_m)
    texture = _texture_near(floor, shade, level, pose.x_m, pose.y_m)
    return render_texture_view(texture, pose, camera, shade.floor_grey)


def render_texture_view(
    texture: FloorTexture, pose: Pose, camera: CameraModel, background_grey: int
) -> GreyImage:
    """Any floor texture seen from `pose`, `background_grey` wherever the texture is not."""
    _check_pose(pose)
    if pose.z_m <= 0:
        return np.full((camera.height_px, camera.width_px), background_grey, np.uint8)
    rotation = camera_to_room(pose)
    centre = np.array([pose.x_m, pose.y_m, pose.z_m])
    room_to_texel = _inverse(texture.texel_to_room.tobytes())
    matrix, width, height = _supersampled(camera)
    corners = np.array([[0, 0], [width - 1, 0], [0, height - 1], [width - 1, height - 1]])
    pixel_to_ray = _inverse(matrix.tobytes())
    corner_rays = (np.column_stack((corners, np.ones(4))) @ pixel_to_ray.T) @ rotation.T
    if not camera.has_distortion and bool(np.all(corner_rays[:, 2] < -1e-9)):
        # Every pixel's ray r meets the floor at c + s r with s = z / -r_z, so in homogeneous
        # coordinates (x, y, 1) ~ (z r_x - x_c r_z, z r_y - y_c r_z, -r_z): one homography
        # (a ray's z is affine in the pixel, so four image corners below the horizon mean
        # every pixel is).
        ray_to_floor = np.array(
            [[pose.z_m, 0.0, -centre[0]], [0.0, pose.z_m, -centre[1]], [0.0, 0.0, -1.0]]
        )
        pixel_to_texel = room_to_texel @ ray_to_floor @ rotation @ pixel_to_ray
        fine = cv2.warpPerspective(
            texture.image,
            pixel_to_texel,
            (width, height),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=background_grey,
        )
    else:
        rays = _pixel_rays(camera) @ rotation.T
        down = rays[..., 2] < -1e-9
        scale = np.where(down, pose.z_m / np.where(down, -rays[..., 2], 1.0), np.nan)
        floor_x = centre[0] + scale * rays[..., 0]
        floor_y = centre[1] + scale * rays[..., 1]
        map_x = np.where(down, (floor_x - texture.x0_m) / texture.texel_m, -10.0)
        map_y = np.where(down, (texture.y0_m - floor_y) / texture.texel_m, -10.0)
        fine = cv2.remap(
            texture.image,
            map_x.astype(np.float32),
            map_y.astype(np.float32),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=background_grey,
        )
    image: GreyImage = cv2.resize(
        fine, (camera.width_px, camera.height_px), interpolation=cv2.INTER_AREA
    )
    return image


def _check_pose(pose: Pose) -> None:
    values = (pose.x_m, pose.y_m, pose.z_m, pose.roll_rad, pose.pitch_rad, pose.yaw_rad)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"cannot render a view from a pose that is not finite: {pose}")
