"""A flight's parameters, from the built-in defaults, a `--config` file and the scenario.

For each table (`[runtime]`, `[control]`, `[plant]`, `[planner]`, `[localization]`): the
dataclass defaults (= configs/default.toml), then that table of the config file if one is
given, then the scenario's own table, key by key (docs/scenario-format.md). Every mistake is
a `ConfigError` naming the file, the table and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from groundstation.config import build, read_config
from groundstation.control.params import ControlParams
from groundstation.control.plant import PlantParams
from groundstation.localization.localizer import Localizer
from groundstation.localization.settings import LocalizationConfig
from groundstation.planning.params import PlannerParams
from groundstation.runtime.params import RuntimeParams
from groundstation.scenario import Scenario, load_planner_defaults, load_scenario

T = TypeVar("T")


@dataclass(frozen=True)
class FlightSetup:
    """Everything a flight is configured with."""

    scenario: Scenario
    runtime: RuntimeParams
    control: ControlParams
    plant: PlantParams
    localization: LocalizationConfig

    @property
    def planner(self) -> PlannerParams:
        return self.scenario.planner

    def localizer(self) -> Localizer:
        loc = self.localization
        return Localizer(loc.pattern, loc.camera, loc.detector)


def _layered(cls: type[T], table: str, config: dict[str, Any], config_source: str,
             scenario: Scenario) -> T:
    value = build(cls, config.get(table, {}), source=config_source, where=table, base=cls())
    return build(cls, scenario.tables.get(table, {}), source=str(scenario.source), where=table,
                 base=value)


def load_setup(scenario_path: str | Path, config_path: str | Path | None = None) -> FlightSetup:
    """The flight of `scenario_path`, with `config_path`'s tables under the scenario's."""
    config = read_config(config_path) if config_path is not None else {}
    source = str(config_path) if config_path is not None else "defaults"
    base_planner = load_planner_defaults(config_path) if config_path is not None else None
    scenario = load_scenario(scenario_path, base_planner)
    return FlightSetup(
        scenario=scenario,
        runtime=_layered(RuntimeParams, "runtime", config, source, scenario),
        control=_layered(ControlParams, "control", config, source, scenario),
        plant=_layered(PlantParams, "plant", config, source, scenario),
        localization=_layered(LocalizationConfig, "localization", config, source, scenario),
    )
