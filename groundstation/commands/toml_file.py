"""The TOML files `identify --out` and `tune --design --out` write: flat tables of numbers and
booleans that `--config` reads back (`groundstation.config.read_config`)."""

from __future__ import annotations

import math
from pathlib import Path

from groundstation.errors import InputError

Table = dict[str, float | bool]


def toml_text(comment: str, tables: dict[str, Table]) -> str:
    """`# comment` lines, then `[name]` and `key = value` per table (floats with 6 significant
    digits: more than any identification or design resolves)."""
    lines = [f"# {line}" if line else "#" for line in comment.splitlines()]
    for name, table in tables.items():
        lines += ["", f"[{name}]"]
        for key, value in table.items():
            if isinstance(value, bool):
                lines.append(f"{key} = {'true' if value else 'false'}")
            else:
                if not math.isfinite(value):
                    raise ValueError(f"[{name}] {key} = {value}: TOML holds finite numbers here")
                lines.append(f"{key} = {float(f'{value:.6g}')!r}")
    return "\n".join(lines) + "\n"


def write_text(path: Path, text: str, option: str) -> None:
    """Write `text` to `path`; any failure is an `InputError` naming `option` and the path (and
    what was begun of the file is removed)."""
    try:
        with path.open("w", encoding="utf-8") as file:
            file.write(text)
    except OSError as exc:
        if path.is_file() and not path.is_symlink():
            path.unlink()
        raise InputError(f"{option} {path}: cannot write: {exc.strerror or exc}") from None
