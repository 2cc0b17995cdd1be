"""The scenario files of the paper's rooms, read from the checkout's `configs/` folder."""

from __future__ import annotations

from pathlib import Path

import groundstation
from groundstation.errors import InputError
from groundstation.scenario import Scenario, load_scenario

CONFIGS = Path(groundstation.__file__).resolve().parent.parent / "configs"


def room_path(name: str) -> Path:
    path = CONFIGS / f"{name}.toml"
    if not path.is_file():
        raise InputError(f"{path}: the paper's room is missing from the checkout")
    return path


def load_room(name: str) -> Scenario:
    return load_scenario(room_path(name))
