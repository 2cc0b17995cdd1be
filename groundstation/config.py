"""Typed configuration: frozen dataclasses built from TOML tables.

Every parameter of the project lives in a frozen dataclass whose field defaults are the
documented defaults (mirrored in `configs/default.toml`, which a test keeps in step). `build`
turns one TOML table into such a dataclass and rejects, with the file, the table and the key
named, an unknown key, a missing required key, a wrong type, a non-finite number, or a value
the dataclass's own `__post_init__` refuses (by raising `FieldError`). `read_config` reads a
`--config` file, whose top-level tables are those of `configs/default.toml` and no other.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import os
import stat
import tomllib
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from groundstation.errors import ConfigError

T = TypeVar("T")

CONFIG_TABLES = ("planner", "localization", "control", "plant", "runtime")
"""The tables a `--config` file may have: those of configs/default.toml."""


class FieldError(ValueError):
    """Raised by a config dataclass's `__post_init__`: `key` is the offending field."""

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}")
        self.key = key
        self.problem = problem


def require(condition: bool, key: str, problem: str) -> None:
    """Raise `FieldError(key, problem)` unless `condition` holds (for `__post_init__`)."""
    if not condition:
        raise FieldError(key, problem)


def read_regular_file(path: Path) -> bytes:
    """The bytes of a regular file; an `OSError` for anything else (a device such as
    /dev/full or /dev/zero would be read forever)."""
    with path.open("rb") as file:
        if not stat.S_ISREG(os.fstat(file.fileno()).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        return file.read()


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning every way it can fail into a `ConfigError` naming the file."""
    path = Path(path)
    try:
        raw = read_regular_file(path)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        return tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def read_config(path: str | Path) -> dict[str, Any]:
    """A `--config` file, every top-level key one of `CONFIG_TABLES` (a misspelt or foreign
    table would otherwise be ignored without a word)."""
    document = read_toml(path)
    unknown = sorted(set(document) - set(CONFIG_TABLES))
    if unknown:
        raise ConfigError(f"{path}: unknown table [{unknown[0]}] (a config has "
                          f"{', '.join(f'[{t}]' for t in CONFIG_TABLES)})")
    return document


def build(
    cls: type[T],
    table: object,
    *,
    source: str,
    where: str,
    base: T | None = None,
) -> T:
    """Build dataclass `cls` from the TOML `table` found at `[where]` of file `source`.

    Keys absent from `table` keep their value in `base` (or the field default). Nested
    dataclass fields are built from sub-tables, recursively, each layered on its current
    value, so a sub-table that names one key changes only that key.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{source}: [{where}] must be a table, got {_kind(table)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{source}: [{where}] unknown key {unknown[0]!r} (known: {', '.join(sorted(fields))})"
        )
    values: dict[str, Any] = {}
    for name, field in fields.items():
        current = getattr(base, name) if base is not None else field.default
        if name in table and dataclasses.is_dataclass(current):
            # A sub-table overrides only the keys it names; the rest keep their values.
            values[name] = build(type(current), table[name], source=source,
                                 where=f"{where}.{name}", base=current)
        elif name in table:
            values[name] = _convert(hints[name], table[name], source, f"{where}.{name}", name)
        elif base is not None:
            values[name] = getattr(base, name)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{source}: [{where}] missing required key {name!r}")
    try:
        return cls(**values)
    except FieldError as exc:
        raise ConfigError(f"{source}: [{where}] {exc.key}: {exc.problem}") from None


def _convert(hint: Any, value: object, source: str, dotted: str, key: str) -> Any:
    origin = typing.get_origin(hint)
    where = f"{source}: key {dotted!r}"
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        return build(hint, value, source=source, where=dotted)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {_kind(value)}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {_kind(value)}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {_kind(value)}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {_kind(value)}")
        return value
    if origin is typing.Literal:
        allowed = typing.get_args(hint)
        if value not in allowed:
            expected = ", ".join(map(repr, allowed))
            raise ConfigError(f"{where}: expected one of {expected}, got {value!r}")
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected an array, got {_kind(value)}")
        if len(args) == 2 and args[1] is Ellipsis:
            item_hints = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} items, got {len(value)}")
            item_hints = list(args)
        return tuple(
            _convert(h, v, source, f"{dotted}[{i}]", key)
            for i, (h, v) in enumerate(zip(item_hints, value, strict=True))
        )
    if origin in (types.UnionType, typing.Union):
        args = typing.get_args(hint)
        non_none = [a for a in args if a is not type(None)]
        if len(non_none) == 1:
            return _convert(non_none[0], value, source, dotted, key)
    raise TypeError(f"config field {dotted!r}: unsupported type {hint!r}")


def _kind(value: object) -> str:
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, Mapping):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return f"{type(value).__name__} {value!r}"
