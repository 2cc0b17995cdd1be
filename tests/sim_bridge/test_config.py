"""The [sim] table: documented defaults, overrides, and errors that name file and key."""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest

from groundstation.config import build
from groundstation.errors import ConfigError
from groundstation.scenario import load_scenario
from sim_bridge.config import SimConfig, sim_config_from_scenario
from sim_bridge.drone import CommandVerdict, SimDrone, VehiclePhase
from tests.sim_bridge.conftest import ScenarioWriter
from tests.support.paths import CONFIGS, REPO_ROOT

DOC = REPO_ROOT / "docs" / "sim_bridge.md"


def _documented_table() -> dict[str, Any]:
    text = DOC.read_text(encoding="utf-8")
    section = text[text.index("## The `[sim]` table") :]
    block = re.search(r"```toml\n(.*?)```", section, re.DOTALL)
    assert block is not None
    table: dict[str, Any] = tomllib.loads(block.group(1))["sim"]
    return table


def _keys(default: Any, table: dict[str, Any], prefix: str) -> tuple[set[str], set[str]]:
    """(keys of the dataclass instance `default`, keys of `table`), dotted, recursively."""
    fields: set[str] = set()
    present: set[str] = {f"{prefix}{k}" for k in table}
    for f in dataclasses.fields(default):
        fields.add(f"{prefix}{f.name}")
        sub = getattr(default, f.name)
        if dataclasses.is_dataclass(sub):
            inner = _keys(sub, table.get(f.name, {}), f"{prefix}{f.name}.")
            fields |= inner[0]
            present |= inner[1]
    return fields, present


def test_documented_table_is_exactly_the_defaults() -> None:
    table = _documented_table()
    assert build(SimConfig, table, source=str(DOC), where="sim") == SimConfig()
    fields, present = _keys(SimConfig(), table, "")
    # Every key is documented, except the two whose default is "absent" (commented out).
    assert fields - present == {"takeoff_height_m", "range_sensor.range_m"}


def test_no_sim_table_means_defaults(write_scenario: ScenarioWriter) -> None:
    assert sim_config_from_scenario(load_scenario(write_scenario())) == SimConfig()


def test_overrides_reach_nested_tables(write_scenario: ScenarioWriter) -> None:
    # An axis of the plant is given whole (the loader builds nested tables from scratch).
    path = write_scenario(
        "[sim]\nvehicle = 'alpha'\n[sim.gusts]\nenabled = true\n[sim.plant.x]\ngain = 5.0\n"
        "time_constant_s = 1.05\ndelay_s = 0.1\nintegrating = false\n"
    )
    config = sim_config_from_scenario(load_scenario(path))
    assert config.vehicle == "alpha"
    assert config.plant.x.gain == 5.0
    assert config.plant.x.time_constant_s == 1.05  # the rest of the axis keeps eq. (1)
    assert config.plant.y.gain == 7.27
    assert config.gusts.enabled and config.gusts.std_mps == SimConfig().gusts.std_mps


@pytest.mark.parametrize(
    ("sim", "expected"),
    [
        ("[sim.camera]\njpeg_quality = 0\n", r"\[sim\.camera\] jpeg_quality: must be in 1..100"),
        ("[sim]\nwarp_drive = true\n", r"\[sim\] unknown key 'warp_drive'"),
        ("[sim]\nvehicle = 'a/b'\n", r"\[sim\] vehicle: must be 1-32 letters"),
        ("[sim.range_sensor]\nsectors = 73\n", r"sectors: must be in 1..72"),
        ("[sim.failsafe]\nstick_timeout_s = 'soon'\n", r"sim\.failsafe\.stick_timeout_s"),
        ("[sim]\nland_speed_mps = 1.0\n", r"land_speed_mps: must be positive and at most"),
        ("[sim]\ntakeoff_height_m = 9.0\n", r"takeoff_height_m: must be in \[0.2"),
    ],
)
def test_bad_values_name_file_table_and_key(
    write_scenario: ScenarioWriter, sim: str, expected: str
) -> None:
    path = write_scenario(sim)
    with pytest.raises(ConfigError, match=expected) as info:
        sim_config_from_scenario(load_scenario(path))
    assert str(Path(path)) in str(info.value)


@pytest.mark.parametrize(
    "path", sorted(p for p in CONFIGS.glob("*.toml") if p.name != "default.toml"), ids=str
)
def test_every_shipped_scenario_builds_a_drone(path: Path) -> None:
    scenario = load_scenario(path)
    sim = SimDrone(scenario, sim_config_from_scenario(scenario), camera=False)
    assert sim.arm().verdict is CommandVerdict.ACCEPTED
    assert sim.takeoff().verdict is CommandVerdict.ACCEPTED
    sim.step_to(5.0)
    assert sim.phase is VehiclePhase.FLYING
    assert sim.truth.clearance_m > 0  # the start is clear of every obstacle and wall
