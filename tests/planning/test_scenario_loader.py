"""Scenario files: every shipped one loads; every malformed one is rejected by file and key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from groundstation.errors import ConfigError
from groundstation.planning.params import PlannerParams
from groundstation.scenario import Obstacle, load_planner_defaults, load_scenario
from tests.planning.shipped import SCENARIOS
from tests.support.paths import CONFIGS
from tests.support.rooms import SQUARE_ROOM

GOOD = SQUARE_ROOM.format(name="probe") + """\
[[obstacles]]
x_m = 1.5
y_m = 1.5
width_m = 0.5
depth_m = 0.5
[[obstacles]]
x_m = 2.5
y_m = 0.5
width_m = 0.3
depth_m = 0.3
known = false
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "probe.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("name", SCENARIOS)
def test_every_shipped_scenario_loads(name: str) -> None:
    path = CONFIGS / f"{name}.toml"
    scenario = load_scenario(path)
    assert scenario.source == str(path)
    assert scenario.room.x_min_m >= -0.25 and scenario.room.x_max_m <= 3.75  # over the tiles


def test_a_good_file_with_defaults_and_foreign_tables(tmp_path: Path) -> None:
    text = GOOD + '[sim]\nseed = 3\n[runtime]\nrate_hz = 15.0\n[planner]\nalpha = 0.2\n'
    scenario = load_scenario(_write(tmp_path, text))
    assert scenario.name == "probe"
    assert scenario.mission.altitude_m == 1.2 and scenario.sensing.range_m == 1.0
    assert scenario.obstacles[1] == Obstacle(2.5, 0.5, 0.3, 0.3, known=False)
    assert scenario.unknown_indices == (1,)
    assert scenario.planner == PlannerParams(alpha=0.2)
    assert dict(scenario.tables["sim"]) == {"seed": 3}
    assert set(scenario.tables) == {"sim", "runtime"}


def test_the_base_planner_is_overridden_by_the_scenario(tmp_path: Path) -> None:
    config = tmp_path / "lab.toml"
    config.write_text('[planner]\nalpha = 0.3\nd0_m = 0.7\n[control]\nanything = 1\n')
    base = load_planner_defaults(config)
    assert base == PlannerParams(alpha=0.3, d0_m=0.7)
    scenario = load_scenario(_write(tmp_path, GOOD + "[planner]\nalpha = 0.2\n"), base)
    assert scenario.planner == PlannerParams(alpha=0.2, d0_m=0.7)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('name = "probe"\n', "", r"missing required key 'name'"),
        ("[mission]\nstart = [0.5, 0.5]\ngoal = [3.0, 3.0]\n", "",
         r"missing required key 'mission'"),
        ("goal = [3.0, 3.0]\n", "", r"\[mission\] missing required key 'goal'"),
        ("width_m = 0.5", "width_m = -0.5", r"\[obstacles\[0\]\] width_m: must be positive"),
        ("depth_m = 0.3", "depth_m = 0", r"\[obstacles\[1\]\] depth_m: must be positive"),
        ("x_m = 1.5", 'x_m = "1.5"', r"key 'obstacles\[0\]\.x_m': expected a number"),
        ("known = false", "known = 0", r"key 'obstacles\[1\]\.known': expected true or false"),
        ("x_max_m = 3.5", "x_max_m = 0.0", r"\[room\] x_max_m: must be greater than x_min_m"),
        ("start = [0.5, 0.5]", "start = [-0.5, 0.5]", r"\[mission\] start: .* outside the room"),
        ("start = [0.5, 0.5]", "start = [0.5]", r"key 'mission\.start': expected 2 items"),
        ("start = [0.5, 0.5]", "start = [0.1, 0.5]", r"start: .* within .* of a wall"),
        ("goal = [3.0, 3.0]", "goal = [1.7, 1.4]",
         r"\[mission\] goal: \(1\.7, 1\.4\) is inside the safety region of obstacles\[0\]"),
        ("goal = [3.0, 3.0]", "goal = [2.6, 0.6]", r"goal: .* safety region of obstacles\[1\]"),
        ('name = "probe"\n', 'name = "probe"\nsensor = 1\n', r"unknown top-level key 'sensor'"),
        ('name = "probe"\n', 'name = "probe"\nsim = 1\n', r"\[sim\] must be a table"),
        ("[room]\n", "[room]\nx_min = 0.0\n", r"\[room\] unknown key 'x_min'"),
        ('name = "probe"\n', 'name = "probe"\n[planner]\nbeta = 0.5\n',
         r"\[planner\] beta: must be >= 1"),
        ('name = "probe"\n', 'name = "probe"\n[sensing]\nrange_m = 0.2\n',
         r"\[sensing\] range_m: must exceed planner\.safety_margin_m"),
        ('name = "probe"\n', 'name = "probe"\n[[obstacles]]\nx_m = 9.0\ny_m = 9.0\n'
         'width_m = 1.0\ndepth_m = 1.0\n', r"\[obstacles\[0\]\] lies entirely outside the room"),
        ('name = "probe"\n', "name = 7\n", r"key 'name': expected a non-empty string"),
        ("[room]\n", "room = 3\n[roomx]\n", r"unknown top-level key 'roomx'"),
    ],
)
def test_malformed_files_name_the_file_key_and_problem(
    tmp_path: Path, old: str, new: str, expected: str
) -> None:
    assert old in GOOD
    path = _write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ConfigError, match=expected) as caught:
        load_scenario(path)
    assert str(caught.value).startswith(f"{path}: ")


def test_an_obstacle_table_that_is_not_an_array(tmp_path: Path) -> None:
    text = "obstacles = 3\n" + GOOD.split("[[obstacles]]")[0]
    with pytest.raises(ConfigError, match=r"key 'obstacles': expected an array of tables"):
        load_scenario(_write(tmp_path, text))


def test_default_config_planner_table_is_exactly_the_built_in_defaults() -> None:
    assert load_planner_defaults(CONFIGS / "default.toml") == PlannerParams()
    table = tomllib.loads((CONFIGS / "default.toml").read_text())["planner"]
    assert set(table) == set(PlannerParams.__dataclass_fields__)
