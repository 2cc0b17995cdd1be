"""Localization speed and accuracy on rendered 320 x 240 bottom-camera frames.

Prints, from one run:
- frames per second of the full localization (grey -> tiles -> pose), one thread, beside
  OpenCV's ArUco detector (cv2.aruco.ArucoDetector, 4x4 dictionary, default parameters) on
  frames of the same size showing ArUco markers of the tile's size at the same places, seen
  from the same poses with the same imperfections; the ratio is ours over ArUco's;
- position and heading error percentiles against the true pose: clean frames at 1.2 m, clean
  frames over the whole envelope, the noisy set;
- the decode rate on the noisy set (frames with a whole tile in view that gave a fix), and the
  count of wrong codes (a fix more than 10 cm or 0.1 rad from the truth, or a tile not in view);
- the same for the extended code's floor of configs/big_room_14m.toml (29 x 29 tiles of 4 x 4
  cells, issue 18): each frame's pose and imperfections again, on that floor, timed in the
  same interleaved passes, so "extended / paper" is the cost of the larger code per frame.

Usage: python bench/bench_localization.py [--frames N] [--repeats R] [--seed S]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import best_s, percentiles
from groundstation.localization.camera import CameraModel
from groundstation.localization.fix import Fix
from groundstation.localization.imaging import degrade, random_imperfections
from groundstation.localization.localizer import Localizer
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.render import (
    FloorShading,
    FloorTexture,
    render_camera_view,
    render_texture_view,
)
from groundstation.localization.visibility import whole_tiles_in_view
from groundstation.runtime.setup import load_setup
from groundstation.types import Pose, wrap_angle_rad

GreyImage = NDArray[np.uint8]
ARUCO_DICTIONARY = cv2.aruco.DICT_4X4_100  # 4x4 bits, enough ids for an 8 x 8 floor
ARUCO_TEXEL_M = 0.002
MAX_TILT_RAD = math.radians(12.0)
BIG_ROOM = Path(__file__).resolve().parent.parent / "configs" / "big_room_14m.toml"


@dataclass(frozen=True)
class Frame:
    pose: Pose
    tiles: GreyImage
    aruco: GreyImage
    whole_tiles: list[tuple[int, int]]
    extended: GreyImage
    """The same view of the extended code's floor."""
    extended_tiles: list[tuple[int, int]]


def aruco_floor(floor: FloorPattern, shading: FloorShading) -> FloorTexture:
    """ArUco markers (side = the tile's side) on paper where the tiles are, on the same floor."""
    x_min, y_min, x_max, y_max = floor.extent_m()
    margin = shading.margin_m
    cols = math.ceil((x_max - x_min + 2 * margin) / ARUCO_TEXEL_M)
    rows = math.ceil((y_max - y_min + 2 * margin) / ARUCO_TEXEL_M)
    image = np.full((rows, cols), shading.floor_grey, np.uint8)
    x0 = x_min - margin + ARUCO_TEXEL_M / 2
    y0 = y_max + margin - ARUCO_TEXEL_M / 2
    side_px = round(floor.tile_side_m / ARUCO_TEXEL_M)
    dictionary = cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY)
    for marker_id, (i, j) in enumerate(floor.codes):
        marker = cv2.aruco.generateImageMarker(dictionary, marker_id, side_px)
        shaded = np.where(marker > 127, shading.paper_grey, shading.ink_grey).astype(np.uint8)
        cx, cy = floor.tile_centre_m(i, j)
        col = round((cx - floor.tile_side_m / 2 - x0) / ARUCO_TEXEL_M)
        row = round((y0 - (cy + floor.tile_side_m / 2)) / ARUCO_TEXEL_M)
        image[row : row + side_px, col : col + side_px] = shaded
    return FloorTexture(image=image, texel_m=ARUCO_TEXEL_M, x0_m=x0, y0_m=y0)


def make_frames(
    count: int,
    rng: np.random.Generator,
    *,
    altitude_m: tuple[float, float],
    noisy: bool,
    floor: FloorPattern,
    extended_floor: FloorPattern,
    camera: CameraModel,
    markers: FloorTexture,
) -> list[Frame]:
    shading = FloorShading()
    x_min, y_min, x_max, y_max = floor.extent_m()
    frames = []
    for _ in range(count):
        pose = Pose(
            x_m=float(rng.uniform(x_min, x_max)),
            y_m=float(rng.uniform(y_min, y_max)),
            z_m=float(rng.uniform(*altitude_m)),
            roll_rad=float(rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)),
            pitch_rad=float(rng.uniform(-MAX_TILT_RAD, MAX_TILT_RAD)),
            yaw_rad=float(rng.uniform(-math.pi, math.pi)),
        )
        tiles = render_camera_view(pose, camera, floor, shading)
        aruco = render_texture_view(markers, pose, camera, shading.floor_grey)
        extended = render_camera_view(pose, camera, extended_floor, shading)
        if noisy:
            effects = random_imperfections(rng)
            seed = int(rng.integers(2**32))
            # The same imperfections, noise included, on every kind of frame.
            tiles = degrade(tiles, effects, np.random.default_rng(seed))
            aruco = degrade(aruco, effects, np.random.default_rng(seed))
            extended = degrade(extended, effects, np.random.default_rng(seed))
        frames.append(Frame(pose, tiles, aruco, whole_tiles_in_view(pose, camera, floor),
                            extended, whole_tiles_in_view(pose, camera, extended_floor)))
    return frames


def locate_all(
    localizer: Localizer, frames: list[Frame], *, with_altitude: bool, extended: bool = False
) -> list[Fix | None]:
    return [
        localizer.locate(
            f.extended if extended else f.tiles,
            altitude_m=f.pose.z_m if with_altitude else None,
            roll_rad=f.pose.roll_rad,
            pitch_rad=f.pose.pitch_rad,
        )
        for f in frames
    ]


def report_accuracy(
    name: str, frames: list[Frame], fixes: list[Fix | None], *, extended: bool = False
) -> None:
    position_mm, yaw_deg = [], []
    expected = decoded = wrong = 0
    for frame, fix in zip(frames, fixes, strict=True):
        in_view = bool(frame.extended_tiles if extended else frame.whole_tiles)
        expected += in_view
        if fix is None:
            continue
        decoded += in_view
        error_m = math.hypot(fix.x_m - frame.pose.x_m, fix.y_m - frame.pose.y_m)
        error_rad = abs(wrap_angle_rad(fix.yaw_rad - frame.pose.yaw_rad))
        if error_m > 0.10 or error_rad > 0.10:
            wrong += 1
        position_mm.append(1000 * error_m)
        yaw_deg.append(math.degrees(error_rad))
    rate = decoded / expected if expected else math.nan
    print(f"{name}: {len(frames)} frames, {expected} with a whole tile in view, "
          f"decode rate {rate:.1%}, fixes {len(position_mm)}, wrong codes {wrong}")
    if position_mm:
        p = percentiles(position_mm, (50, 95, 99, 100))
        y = percentiles(yaw_deg, (50, 95, 99, 100))
        print(f"  position error mm  p50 {p[0]:.2f}  p95 {p[1]:.2f}  p99 {p[2]:.2f}  "
              f"max {p[3]:.2f}")
        print(f"  yaw error deg      p50 {y[0]:.3f}  p95 {y[1]:.3f}  p99 {y[2]:.3f}  "
              f"max {y[3]:.3f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames per set")
    parser.add_argument("--repeats", type=int, default=9, help="timed passes, best kept")
    parser.add_argument("--seed", type=int, default=2024)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    floor, camera = FloorPattern(), CameraModel()
    extended_floor = load_setup(BIG_ROOM).localization.pattern
    markers = aruco_floor(floor, FloorShading())
    rng = np.random.default_rng(args.seed)

    def frames(altitude_m: tuple[float, float], noisy: bool) -> list[Frame]:
        return make_frames(args.frames, rng, altitude_m=altitude_m, noisy=noisy, floor=floor,
                           extended_floor=extended_floor, camera=camera, markers=markers)

    at_nominal = frames((1.2, 1.2), noisy=False)
    envelope = frames((0.8, 1.6), noisy=False)
    noisy = frames((0.8, 1.6), noisy=True)
    localizer = Localizer(floor, camera)
    extended_localizer = Localizer(extended_floor, camera)
    detector = cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY), cv2.aruco.DetectorParameters()
    )
    print(f"cv2 {cv2.__version__}, one thread, {camera.width_px} x {camera.height_px} frames, "
          f"best of {args.repeats} passes, seed {args.seed}")
    print("speed (frames per second):")
    for name, batch in (("clean 1.2 m", at_nominal), ("clean 0.8-1.6 m", envelope),
                        ("noisy 0.8-1.6 m", noisy)):

        def ours_pass(batch: list[Frame] = batch) -> None:
            locate_all(localizer, batch, with_altitude=True)

        def aruco_pass(batch: list[Frame] = batch) -> None:
            for frame in batch:
                detector.detectMarkers(frame.aruco)

        def extended_pass(batch: list[Frame] = batch) -> None:
            locate_all(extended_localizer, batch, with_altitude=True, extended=True)

        # Interleaved pass by pass, so that load from elsewhere falls on all alike.
        ours, aruco, wide = best_s([ours_pass, aruco_pass, extended_pass], args.repeats)
        ours_fps, aruco_fps = len(batch) / ours, len(batch) / aruco
        print(f"  {name:16s} localization {ours_fps:7.0f}  ArUco detection {aruco_fps:7.0f}  "
              f"ratio {ours_fps / aruco_fps:.2f}  extended code {len(batch) / wide:7.0f}  "
              f"time extended / paper {wide / ours:.2f}")
    print("accuracy (roll and pitch from the true pose):")
    report_accuracy("clean 1.2 m, altitude given", at_nominal,
                    locate_all(localizer, at_nominal, with_altitude=True))
    report_accuracy("clean 1.2 m, altitude from tiles", at_nominal,
                    locate_all(localizer, at_nominal, with_altitude=False))
    report_accuracy("clean 0.8-1.6 m, altitude given", envelope,
                    locate_all(localizer, envelope, with_altitude=True))
    report_accuracy("noisy 0.8-1.6 m, altitude given", noisy,
                    locate_all(localizer, noisy, with_altitude=True))
    report_accuracy("noisy 0.8-1.6 m, altitude from tiles", noisy,
                    locate_all(localizer, noisy, with_altitude=False))
    for label, batch in (("clean 1.2 m", at_nominal), ("clean 0.8-1.6 m", envelope),
                         ("noisy 0.8-1.6 m", noisy)):
        report_accuracy(f"extended code, {label}, altitude given", batch,
                        locate_all(extended_localizer, batch, with_altitude=True, extended=True),
                        extended=True)
    found = sum(
        1 for f in noisy if f.whole_tiles and detector.detectMarkers(f.aruco)[1] is not None
    )
    expected = sum(1 for f in noisy if f.whole_tiles)
    print(f"ArUco on the noisy set: a marker found in {found / expected:.1%} of the frames "
          "with a whole marker in view")


if __name__ == "__main__":
    main()
