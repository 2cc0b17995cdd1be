"""`groundstation localize IMAGE`: read the floor tiles in one bottom-camera image.

Prints the drone's pose in the room frame (docs/localization.md). An image that cannot be read
(missing, empty, truncated, corrupt, or of another size than the camera's) is an error naming
the file, exit 2; an image with no tile read with certainty is `found: false`, exit 0.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cv2
import numpy as np

from groundstation.config import read_regular_file
from groundstation.errors import InputError
from groundstation.localization.camera import CameraModel
from groundstation.localization.fix import Fix
from groundstation.localization.localizer import Localizer
from groundstation.localization.settings import load_camera, load_localization
from groundstation.scenario import MAX_ALTITUDE_M


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("image", type=Path, metavar="IMAGE", help="a PNG, JPEG, BMP, ... image")
    parser.add_argument(
        "--altitude-m", type=float, help="camera height above the floor (else from tile size)"
    )
    parser.add_argument("--roll-rad", type=float, default=0.0, help="roll, right side down +")
    parser.add_argument("--pitch-rad", type=float, default=0.0, help="pitch, nose up +")
    parser.add_argument("--camera", type=Path, metavar="FILE", help="a camera file ([camera])")
    parser.add_argument(
        "--config", type=Path, metavar="FILE", help="a config with [localization.*] tables"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    for name in ("altitude_m", "roll_rad", "pitch_rad"):
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise InputError(f"--{name.replace('_', '-')} must be a finite number, got {value}")
    if args.altitude_m is not None and not 0 < args.altitude_m <= MAX_ALTITUDE_M:
        raise InputError(f"--altitude-m must be positive and at most {MAX_ALTITUDE_M:g} m, "
                         f"got {args.altitude_m}")
    for name in ("roll_rad", "pitch_rad"):
        if abs(getattr(args, name)) >= math.pi / 2:  # the camera would look at the ceiling
            raise InputError(f"--{name.replace('_', '-')} must be within +-pi/2, "
                             f"got {getattr(args, name)}")
    config = load_localization(args.config)
    camera = load_camera(args.camera) if args.camera is not None else config.camera
    image = read_frame(args.image, camera)
    fix = Localizer(config.pattern, camera, config.detector).locate(
        image, altitude_m=args.altitude_m, roll_rad=args.roll_rad, pitch_rad=args.pitch_rad
    )
    result = fix_to_json(fix)
    if args.json:
        print(json.dumps(result))
    elif fix is None:
        print(f"{args.image}: no tile found")
    else:
        print(
            f"{args.image}: tile {fix.tile}, x {fix.x_m:.3f} m, y {fix.y_m:.3f} m, "
            f"yaw {fix.yaw_rad:.4f} rad, altitude {fix.altitude_m:.3f} m, "
            f"quality {fix.quality:.2f}, tiles seen {fix.tiles_seen}"
        )
    return 0


def read_frame(path: Path, camera: CameraModel) -> np.ndarray:
    """The image at `path` as a frame of `camera`, or an InputError naming the file."""
    try:
        data = read_regular_file(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if not data:
        raise InputError(f"{path}: empty file, not an image")
    # OpenCV refuses truncated PNG and JPEG files outright (None), as it does corrupt ones.
    image: np.ndarray | None = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise InputError(f"{path}: not a readable image (corrupt, truncated or unknown format)")
    channels = 1 if image.ndim == 2 else image.shape[2]
    if channels not in (1, 3, 4):
        raise InputError(f"{path}: {channels} channels; a frame is grey, BGR or BGRA")
    height, width = image.shape[:2]
    if (width, height) != (camera.width_px, camera.height_px):
        raise InputError(
            f"{path}: image is {width} x {height} px but the camera is "
            f"{camera.width_px} x {camera.height_px} px (give its --camera file)"
        )
    return image


def fix_to_json(fix: Fix | None) -> dict[str, object]:
    """The JSON object of the command: always the same keys, null when nothing was found."""
    if fix is None:
        return {
            "found": False,
            "tile": None,
            "x_m": None,
            "y_m": None,
            "yaw_rad": None,
            "altitude_m": None,
            "quality": None,
            "tiles_seen": 0,
            "tiles_read": [],
        }
    return {
        "found": True,
        "tile": [fix.tile[0], fix.tile[1]],
        "x_m": fix.x_m,
        "y_m": fix.y_m,
        "yaw_rad": fix.yaw_rad,
        "altitude_m": fix.altitude_m,
        "quality": fix.quality,
        "tiles_seen": fix.tiles_seen,
        "tiles_read": [[i, j] for i, j in fix.tiles_read],
    }
