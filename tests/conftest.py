"""Shared test fixtures (plain helpers live in `tests/support/`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.paths import CONFIGS


@pytest.fixture
def configs_dir() -> Path:
    return CONFIGS
