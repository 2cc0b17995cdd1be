"""The localization's parameters from TOML: `[localization.*]` tables and camera files.

A config file may hold `[localization.pattern]` (FloorPattern), `[localization.camera]`
(CameraModel) and `[localization.detector]` (LocalizerParams); each key it names overrides
that default, the others keep theirs. A camera file (`--camera`, e.g.
configs/cameras/ardrone2_bottom.toml) holds one `[camera]` table with a CameraModel's keys:
a lab puts its own calibrated intrinsics and distortion there.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from groundstation.config import build, read_config, read_toml
from groundstation.errors import ConfigError
from groundstation.localization.camera import CameraModel
from groundstation.localization.localizer import LocalizerParams
from groundstation.localization.pattern import FloorPattern


@dataclass(frozen=True)
class LocalizationConfig:
    """The `[localization]` tables."""

    pattern: FloorPattern = field(default_factory=FloorPattern)
    camera: CameraModel = field(default_factory=CameraModel)
    detector: LocalizerParams = field(default_factory=LocalizerParams)


def load_localization(path: str | Path | None) -> LocalizationConfig:
    """The `[localization]` tables of config file `path` (the defaults when None)."""
    if path is None:
        return LocalizationConfig()
    document = read_config(path)
    return build(
        LocalizationConfig, document.get("localization", {}), source=str(path), where="localization"
    )


def load_camera(path: str | Path) -> CameraModel:
    """The `[camera]` table of camera file `path`."""
    document = read_toml(path)
    if "camera" not in document:
        raise ConfigError(f"{path}: no [camera] table (a camera file holds one)")
    unexpected = sorted(set(document) - {"camera"})
    if unexpected:
        raise ConfigError(f"{path}: unknown table or key {unexpected[0]!r} (only [camera])")
    return build(CameraModel, document["camera"], source=str(path), where="camera")
