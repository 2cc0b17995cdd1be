"""The flight log: one JSON object per line, flushed at least every 100 ms.

Each record is a JSON object with a `"kind"` (`header`, `tick`, `event`, `summary`) and the
time `t_s` on the flight clock. A non-finite number is written as `null` (JSON has no NaN),
so the file always parses. A crash loses at most the records since the last flush; the
reader returns every complete record and ignores a torn last line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any

from groundstation.errors import InputError

FLUSH_EVERY_S = 0.1


def _finite(value: Any) -> Any:
    """Replace non-finite floats by None, recursively (JSON has no NaN or Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


class FlightLogWriter:
    """Append records; `append` flushes when the last flush is `FLUSH_EVERY_S` old."""

    def __init__(self, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[str] = path.open("w", encoding="utf-8")
        self._last_flush_s = -math.inf
        self.records = 0

    def append(self, record: Mapping[str, Any], now_s: float) -> None:
        self._file.write(json.dumps(_finite(record), allow_nan=False, separators=(",", ":")))
        self._file.write("\n")
        self.records += 1
        if now_s - self._last_flush_s >= FLUSH_EVERY_S:
            self.flush(now_s)

    def flush(self, now_s: float) -> None:
        self._file.flush()
        self._last_flush_s = now_s

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_flight_log(path: Path) -> Iterator[dict[str, Any]]:
    """Every complete record of a log; a torn last line (a crash mid-write) is skipped."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read flight log: {exc}") from None
    lines = text.split("\n")
    torn_tail = not text.endswith("\n")
    for number, line in enumerate(lines, start=1):
        if not line:
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            if torn_tail and number == len(lines):
                return
            raise InputError(f"{path}:{number}: not a flight-log record") from None
        if not isinstance(record, dict) or "kind" not in record:
            raise InputError(f"{path}:{number}: not a flight-log record (no 'kind')")
        yield record
