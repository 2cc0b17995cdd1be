"""Fixtures for the emulator's tests: small scenario files written into tmp_path."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

ROOM = """
name = "{name}"
[room]
x_min_m = -0.25
x_max_m = 3.75
y_min_m = -0.25
y_max_m = 3.75
[mission]
start = [0.5, 0.5]
goal = [{goal_x}, {goal_y}]
altitude_m = 1.2
[sensing]
range_m = 1.0
[[obstacles]]
x_m = 1.5
y_m = 1.5
width_m = 0.5
depth_m = 0.5
known = true
[[obstacles]]
x_m = 2.0
y_m = 0.25
width_m = 0.4
depth_m = 0.5
known = false
"""

ScenarioWriter = Callable[..., Path]


@pytest.fixture
def write_scenario(tmp_path: Path) -> ScenarioWriter:
    """Write a two-obstacle 4 m room (start (0.5, 0.5)) plus `sim` (raw TOML: a [sim] table)."""

    def write(
        sim: str = "", name: str = "test_room", goal: tuple[float, float] = (3.0, 3.0)
    ) -> Path:
        path = tmp_path / f"{name}.toml"
        text = ROOM.format(name=name, goal_x=goal[0], goal_y=goal[1])
        path.write_text(text + "\n" + sim, encoding="utf-8")
        return path

    return write
