"""Shared test fixtures (plain helpers live in `tests/support/`)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from groundstation.cli import SINGLE_THREADED
from tests.support.paths import CONFIGS

# As `groundstation` runs (groundstation.cli): BLAS threads only slow tiny matrices down.
# Before any test imports numpy (neither pytest nor these imports do).
for _name in SINGLE_THREADED:
    os.environ.setdefault(_name, "1")


@pytest.fixture(autouse=True)
def operator_key_home(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Every test (and every program it starts) keeps its operator key under tmp_path,
    never in the user's ~/.config."""
    home = tmp_path / "xdg-config"
    monkeypatch.setenv("XDG_CONFIG_HOME", str(home))
    return home


@pytest.fixture
def configs_dir() -> Path:
    return CONFIGS
