"""The [localization.*] tables of configs/default.toml and the camera file are the defaults."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from groundstation.errors import ConfigError
from groundstation.localization.camera import CameraModel
from groundstation.localization.localizer import LocalizerParams
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.settings import (
    LocalizationConfig,
    load_camera,
    load_localization,
)


def test_default_toml_holds_exactly_the_defaults(configs_dir: Path) -> None:
    config = load_localization(configs_dir / "default.toml")
    assert config == LocalizationConfig()
    assert config.pattern == FloorPattern()
    assert config.camera == CameraModel()
    assert config.detector == LocalizerParams()


def test_default_toml_names_every_key(configs_dir: Path) -> None:
    tables = tomllib.loads((configs_dir / "default.toml").read_text())["localization"]
    for name, cls in (("pattern", FloorPattern), ("camera", CameraModel),
                      ("detector", LocalizerParams)):
        assert set(tables[name]) == set(cls.__dataclass_fields__), name


def test_the_ardrone_camera_file_is_the_default_camera(configs_dir: Path) -> None:
    assert load_camera(configs_dir / "cameras" / "ardrone2_bottom.toml") == CameraModel()


def test_a_config_overrides_only_what_it_names(tmp_path: Path) -> None:
    path = tmp_path / "lab.toml"
    path.write_text(
        "[localization.camera]\nfx_px = 312.5\ndistortion = [-0.1, 0.02, 0, 0, 0]\n"
        "[localization.detector]\ndecision_margin = 0.25\n"
    )
    config = load_localization(path)
    assert config.camera == CameraModel(fx_px=312.5, distortion=(-0.1, 0.02, 0.0, 0.0, 0.0))
    assert config.detector == LocalizerParams(decision_margin=0.25)
    assert config.pattern == FloorPattern()
    assert load_localization(None) == LocalizationConfig()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[localization.pattern]\ntiles_x = 9\n", r"\[localization.pattern\] tiles_x: must be"),
        ("[localization.detector]\ndecision_margin = 0.6\n", "decision_margin: must be in"),
        ("[localization.detector]\ngap_margin = 0.5\n", "gap_margin"),
        ("[localization.camera]\ndistortion = [0, 0]\n", "expected 5 items"),
        ("[localization.lens]\nx = 1\n", "unknown key 'lens'"),
    ],
)
def test_bad_tables_name_file_table_and_key(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as raised:
        load_localization(path)
    assert "bad.toml" in str(raised.value)


def test_camera_file_needs_its_table(tmp_path: Path) -> None:
    path = tmp_path / "cam.toml"
    path.write_text("fx_px = 300\n")
    with pytest.raises(ConfigError, match="no \\[camera\\] table"):
        load_camera(path)
    path.write_text("[camera]\nfx_px = 300\n[lens]\nk = 1\n")
    with pytest.raises(ConfigError, match="unknown table or key 'lens'"):
        load_camera(path)
