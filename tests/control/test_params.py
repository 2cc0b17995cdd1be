"""The [control] and [plant] tables: in step with configs/default.toml, layered, checked."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.config import read_toml
from groundstation.control.params import (
    ControlParams,
    FollowerParams,
    control_params_from,
    plant_params_from,
)
from groundstation.control.pd import PdGains
from groundstation.control.plant import PlantParams
from groundstation.errors import ConfigError


def test_default_toml_holds_exactly_the_built_in_defaults(configs_dir: Path) -> None:
    file = configs_dir / "default.toml"
    doc = read_toml(file)
    assert control_params_from(doc, str(file)) == ControlParams()
    assert plant_params_from(doc, str(file)) == PlantParams()
    # Every key of the dataclasses is written out in the file, and nothing else.
    assert set(doc["control"]) == {
        "loop_rate_hz", "pade_order", "pd_x", "pd_y", "pd_altitude", "pd_yaw", "compensation",
        "follower",
    }
    for axis in ("x", "y", "altitude", "yaw"):
        assert set(doc["control"][f"pd_{axis}"]) == set(PdGains.__dataclass_fields__)
        assert set(doc["plant"][axis]) == {"gain", "time_constant_s", "delay_s", "integrating"}
    assert set(doc["control"]["follower"]) == set(FollowerParams.__dataclass_fields__)


def test_the_paper_controllers_are_the_defaults() -> None:
    params = ControlParams()
    assert (params.pd_x.gain, params.pd_x.derivative_time_s) == (0.45, 1.64)
    assert params.pd_y == params.pd_x
    assert (params.pd_altitude.gain, params.pd_altitude.derivative_time_s) == (4.0, 0.0)
    assert (params.compensation.threshold_m, params.compensation.exponent) == (0.5, 4.0)
    assert params.loop_period_s == pytest.approx(1.0 / 15.0)


def test_a_sub_table_overrides_only_its_own_keys() -> None:
    doc = {"control": {"pd_x": {"gain": 0.5}, "follower": {"yaw_mode": "hold"}},
           "plant": {"yaw": {"delay_s": 0.005}}}
    params = control_params_from(doc, "f.toml")
    assert params.pd_x.gain == 0.5
    assert params.pd_x.derivative_time_s == 1.64  # the paper's, not the class default 0
    assert params.pd_y == ControlParams().pd_y
    assert params.follower.yaw_mode == "hold"
    assert params.follower.acceleration_mps2 == FollowerParams().acceleration_mps2
    plant = plant_params_from(doc, "f.toml")
    assert plant.yaw.delay_s == 0.005 and plant.yaw.gain == 2.94 and plant.yaw.integrating
    assert control_params_from({}, "f.toml") == ControlParams()


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"control": {"pd_x": {"gian": 1}}}, r"f\.toml: \[control\.pd_x\] unknown key 'gian'"),
        ({"control": {"pd_yaw": {"gain": -1}}}, r"\[control\.pd_yaw\] gain: must not be negative"),
        ({"control": {"follower": {"yaw_mode": "spin"}}},
         r"'control\.follower\.yaw_mode': expected one of 'path', 'hold'"),
        ({"control": {"loop_rate_hz": 0}}, r"\[control\] loop_rate_hz: must be positive"),
        ({"control": {"compensation": 3}}, r"\[control\.compensation\] must be a table"),
        ({"plant": {"x": {"gain": "fast"}}}, r"'plant\.x\.gain': expected a number"),
    ],
)
def test_bad_tables_are_named(doc: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        _load_both(doc)


def _load_both(doc: dict[str, object]) -> tuple[ControlParams, PlantParams]:
    return control_params_from(doc, "f.toml"), plant_params_from(doc, "f.toml")
