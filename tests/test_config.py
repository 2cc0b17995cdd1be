"""The typed config loader: every way a file can be wrong is named, with file and key."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import pytest

from groundstation.config import CONFIG_TABLES, build, read_config, read_toml, require
from groundstation.errors import ConfigError
from tests.support.paths import CONFIGS


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0


@dataclass(frozen=True)
class Sample:
    step_m: float
    count: int = 3
    mode: Literal["a", "b"] = "a"
    point: tuple[float, float] = (0.0, 0.0)
    inner: Inner = Inner()

    def __post_init__(self) -> None:
        require(self.step_m > 0, "step_m", "must be positive")


def test_builds_with_defaults_and_int_as_float() -> None:
    got = build(Sample, {"step_m": 2, "point": [1, 2.5]}, source="f.toml", where="t")
    assert got == Sample(step_m=2.0, point=(1.0, 2.5))
    assert isinstance(got.step_m, float)


def test_base_values_are_kept_for_absent_keys() -> None:
    base = Sample(step_m=0.5, count=7)
    got = build(Sample, {"count": 9}, source="f.toml", where="t", base=base)
    assert got == Sample(step_m=0.5, count=9)


def test_nested_table() -> None:
    got = build(Sample, {"step_m": 1, "inner": {"gain": 4}}, source="f.toml", where="t")
    assert got.inner == Inner(gain=4.0)


@pytest.mark.parametrize(
    ("table", "expected"),
    [
        ({}, r"f\.toml: \[t\] missing required key 'step_m'"),
        ({"step_m": 1, "stepp": 2}, r"\[t\] unknown key 'stepp'"),
        ({"step_m": "1"}, r"key 't\.step_m': expected a number, got str '1'"),
        ({"step_m": True}, r"key 't\.step_m': expected a number, got a boolean"),
        ({"step_m": float("nan")}, r"key 't\.step_m': expected a finite number"),
        ({"step_m": 1, "count": 1.5}, r"key 't\.count': expected an integer"),
        ({"step_m": 1, "mode": "c"}, r"key 't\.mode': expected one of 'a', 'b'"),
        ({"step_m": 1, "point": [1]}, r"key 't\.point': expected 2 items, got 1"),
        ({"step_m": 1, "point": [1, "x"]}, r"key 't\.point\[1\]': expected a number"),
        ({"step_m": 1, "inner": 3}, r"\[t\.inner\] must be a table"),
        ({"step_m": -1}, r"f\.toml: \[t\] step_m: must be positive"),
    ],
)
def test_rejections_name_file_and_key(table: dict[str, object], expected: str) -> None:
    with pytest.raises(ConfigError, match=expected):
        build(Sample, table, source="f.toml", where="t")


def test_read_toml_errors_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=r"nope\.toml: cannot read"):
        read_toml(missing)
    broken = tmp_path / "broken.toml"
    broken.write_text("a = [1,\n")
    with pytest.raises(ConfigError, match=r"broken\.toml: invalid TOML"):
        read_toml(broken)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match=r"bin\.toml: not UTF-8"):
        read_toml(binary)


@dataclass(frozen=True)
class Outer:
    inner: Inner = Inner(gain=5.0)
    other: Inner = Inner(gain=6.0)


def test_a_sub_table_overrides_only_its_keys_on_the_current_value() -> None:
    got = build(Outer, {"inner": {}}, source="f.toml", where="t")
    assert got == Outer()
    base = Outer(inner=Inner(gain=7.0))
    assert build(Outer, {"other": {"gain": 1}}, source="f.toml", where="t", base=base) == Outer(
        inner=Inner(gain=7.0), other=Inner(gain=1.0))


def test_a_config_has_the_default_configs_tables_and_no_other(tmp_path: Path) -> None:
    assert set(read_config(CONFIGS / "default.toml")) == set(CONFIG_TABLES)
    path = tmp_path / "typo.toml"
    path.write_text("[bogus]\nx = 1\n")  # was ignored without a word (issue 11, finding 10)
    with pytest.raises(ConfigError, match=r"typo\.toml: unknown table \[bogus\]"):
        read_config(path)


def test_a_device_is_not_read_forever() -> None:
    with pytest.raises(ConfigError, match="/dev/full: cannot read: not a regular file"):
        read_toml("/dev/full")  # read zeros until memory ran out before
