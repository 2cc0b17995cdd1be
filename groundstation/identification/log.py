"""The excitation log: what an identification experiment flew, one JSON object per line.

    {"schema": "groundstation.excitation/1", "axes": ["x", "y", "altitude", "yaw"],
     "sample_period_s": {"x": 0.0667, "y": 0.0667, "altitude": 0.0667, "yaw": 0.005}}
    {"t_s": 12.4, "axis": "x", "input": 0.08, "output": 0.031}
    ...

The first line is the header: the axes excited, in order, and the sample period of each (the
loop period; yaw may be sampled faster, as the paper did at 5 ms: its 31 ms lag is under half
a 15 Hz sample). Then one line per sample of one axis's experiment, in time order:

- `t_s`: the ground station's clock [s] when the sample was taken;
- `input`: the normalized command V_in of eq. (1) sent at `t_s` on that axis (the hold loop's
  share included: the whole command), held until the next sample;
- `output`: the measurement taken at `t_s`, before that command: the body velocity [m/s]
  (x forward, y left) for x and y, the height above the floor [m] for altitude, the heading
  [rad] for yaw (wrapped or not: the reader unwraps it).

The identification experiment writes it (`groundstation experiment`; in the tests, the
emulator's experiment of tests/identification/emulator_experiment.py); `groundstation
identify` reads it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, cast

import numpy as np

from groundstation.config import read_regular_file
from groundstation.control.plant import AXES, Axis
from groundstation.errors import InputError

SCHEMA = "groundstation.excitation/1"


@dataclass(frozen=True)
class AxisRecord:
    """One axis's experiment: samples every `sample_period_s`, input and output aligned."""

    axis: Axis
    sample_period_s: float
    t_s: np.ndarray
    input: np.ndarray
    output: np.ndarray


class ExcitationLogWriter:
    """Writes the header at once, then `sample` lines; a context manager that closes the file."""

    def __init__(self, path: Path, sample_period_s: dict[Axis, float]) -> None:
        for axis, period in sample_period_s.items():
            if axis not in AXES or not (math.isfinite(period) and period > 0):
                raise ValueError(f"bad axis or sample period: {axis!r}, {period!r}")
        self._file: IO[str] = path.open("w", encoding="utf-8")
        self._write({"schema": SCHEMA, "axes": list(sample_period_s),
                     "sample_period_s": dict(sample_period_s)})

    def sample(self, t_s: float, axis: Axis, input_value: float, output: float) -> None:
        self._write({"t_s": round(t_s, 6), "axis": axis, "input": input_value,
                     "output": output})

    def _write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(record, allow_nan=False) + "\n")

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ExcitationLogWriter:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()


def read_excitation_log(path: Path) -> dict[Axis, AxisRecord]:
    """Every axis of the header with its samples; an `InputError` naming the file, and the line
    or the axis, for anything unreadable."""
    try:
        text = read_regular_file(path).decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        why = exc.strerror if isinstance(exc, OSError) else "not UTF-8 text"
        raise InputError(f"{path}: cannot read: {why or exc}") from None
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1) if line.strip()]
    if not lines:
        raise InputError(f"{path}: empty, not an excitation log")
    header = _json_line(path, *lines[0])
    if header.get("schema") != SCHEMA:
        raise InputError(f"{path}: line 1 is not a {SCHEMA} header")
    periods = _periods(path, header)
    columns: dict[Axis, list[tuple[float, float, float]]] = {axis: [] for axis in periods}
    for number, line in lines[1:]:
        sample = _json_line(path, number, line)
        axis = sample.get("axis")
        values = tuple(sample.get(key) for key in ("t_s", "input", "output"))
        if axis not in columns or not all(_is_number(v) for v in values):
            raise InputError(f"{path}: line {number}: expected a sample of an axis of the "
                             f"header ({', '.join(columns)}) with numbers t_s, input, output")
        columns[cast(Axis, axis)].append(cast(tuple[float, float, float], values))
    records = {}
    for axis, rows in columns.items():
        data = np.array(rows, dtype=float).reshape(-1, 3)
        output = np.unwrap(data[:, 2]) if axis == "yaw" else data[:, 2]
        records[axis] = AxisRecord(axis, periods[axis], data[:, 0], data[:, 1], output)
    return records


def _json_line(path: Path, number: int, line: str) -> dict[str, Any]:
    try:
        record = json.loads(line)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: line {number}: not JSON ({exc.msg})") from None
    if not isinstance(record, dict):
        raise InputError(f"{path}: line {number}: not a JSON object")
    return record


def _periods(path: Path, header: dict[str, Any]) -> dict[Axis, float]:
    axes, periods = header.get("axes"), header.get("sample_period_s")
    if not isinstance(axes, list) or not axes or not isinstance(periods, dict):
        raise InputError(f"{path}: the header needs a list 'axes' and a table "
                         f"'sample_period_s'")
    result: dict[Axis, float] = {}
    for axis in axes:
        period = periods.get(axis) if isinstance(axis, str) else None
        if axis not in AXES or axis in result:
            raise InputError(f"{path}: header axis {axis!r}: expected each of "
                             f"{', '.join(AXES)} at most once")
        if not (_is_number(period) and cast(float, period) > 0):
            raise InputError(f"{path}: header: axis {axis}: sample_period_s must be a "
                             f"positive number, got {period!r}")
        result[cast(Axis, axis)] = cast(float, period)
    return result


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(
        value)
