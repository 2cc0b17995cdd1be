"""The [runtime] tables: configs/default.toml holds exactly the defaults, a bad value names
its file, table and key, and a config file and a scenario layer key by key."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from groundstation.config import build, read_toml
from groundstation.errors import ConfigError
from groundstation.runtime.params import RuntimeParams
from groundstation.runtime.setup import load_setup
from tests.support.rooms import SQUARE_ROOM

ROOM = SQUARE_ROOM.format(name="box")


def test_default_toml_holds_the_runtime_defaults(configs_dir: Path) -> None:
    document = read_toml(configs_dir / "default.toml")
    params = build(RuntimeParams, document["runtime"], source="default.toml", where="runtime")
    assert params == RuntimeParams()
    # Every key of every table and sub-table is written out, so the file documents them all.
    tables: list[tuple[str, dict[str, Any], Any]] = [("runtime", document["runtime"], params)]
    while tables:
        where, table, value = tables.pop()
        assert set(table) == {f.name for f in dataclasses.fields(value)}, where
        tables += [(f"{where}.{name}", table[name], getattr(value, name))
                   for name in table if dataclasses.is_dataclass(getattr(value, name))]


def test_a_bad_value_names_the_file_table_and_key(tmp_path: Path) -> None:
    scenario = tmp_path / "room.toml"
    scenario.write_text(ROOM + "[runtime.mission]\ncruise_speed_mps = -0.3\n")
    with pytest.raises(ConfigError, match=r"room\.toml: \[runtime\.mission\] cruise_speed_mps: "
                                          "must be positive"):
        load_setup(scenario)
    scenario.write_text(ROOM + "[runtime]\nvehicle = \"no spaces\"\n")
    with pytest.raises(ConfigError, match=r"\[runtime\] vehicle: vehicle name"):
        load_setup(scenario)
    scenario.write_text(ROOM + "[runtime.zenoh]\nlisten = [\"localhost\"]\n")
    with pytest.raises(ConfigError, match=r"\[runtime\.zenoh\] listen"):
        load_setup(scenario)


def test_the_scenario_overrides_the_config_file_key_by_key(tmp_path: Path) -> None:
    config = tmp_path / "lab.toml"
    config.write_text("[runtime]\nvehicle = \"lab7\"\n[runtime.mission]\narrival_hover_s = 5.0\n"
                      "abort_hover_s = 1.0\n[control]\nloop_rate_hz = 20.0\n")
    scenario = tmp_path / "room.toml"
    scenario.write_text(ROOM + "[runtime.mission]\narrival_hover_s = 7.0\n")
    setup = load_setup(scenario, config)
    assert setup.runtime.vehicle == "lab7"
    assert setup.runtime.mission.arrival_hover_s == 7.0
    assert setup.runtime.mission.abort_hover_s == 1.0
    assert setup.runtime.mission.cruise_speed_mps == RuntimeParams().mission.cruise_speed_mps
    assert setup.control.loop_rate_hz == 20.0
