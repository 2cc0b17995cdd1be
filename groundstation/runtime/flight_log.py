"""The flight log: one JSON object per line, flushed at least every 100 ms.

Each record is a JSON object with a `"kind"` (`header`, `tick`, `event`, `summary`) and the
time `t_s` on the flight clock. A non-finite number is written as `null` (JSON has no NaN),
so the file always parses. A crash loses at most the records since the last flush; the
reader returns every complete record and ignores a torn last line.

Logging never takes a flight down (reliability plan, R15): once the first flush has
succeeded, a write that fails (a full disk, EIO, a read-only remount, `/dev/full`) is not
raised, nor is a file deleted under it (a vanished folder) left to swallow the records. The
writer degrades instead: it stops writing to disk, keeps the records of the last `RING_S`
seconds in memory and tries once, at `close`, to write them after the last complete line on
disk (in a new file after the header when the old one was deleted). `failure` says what
went wrong and `records_lost` how many records are on neither the disk nor in that ring. A
failure before the first flush (the header) is an `InputError`: the flight has not begun
and should not.
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import math
import os
from collections import deque
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.config import read_regular_file
from groundstation.errors import InputError

log = logging.getLogger(__name__)

FLUSH_EVERY_S = 0.1
RING_S = 10.0  # what a degraded log keeps in memory: about the last 10 s of the flight
RING_MAX_RECORDS = 2000  # and never more than this many records (an event flood)


def _finite(value: Any) -> Any:
    """Replace non-finite floats by None, recursively (JSON has no NaN or Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


# One encoder for every record (json.dumps would build one a call); records hold no cycles.
_to_json = json.JSONEncoder(allow_nan=False, separators=(",", ":"), check_circular=False).encode


def _encode(record: Mapping[str, Any]) -> bytes:
    try:  # nearly every record: all numbers finite, encoded without a cleaned copy
        line = _to_json(record)
    except (ValueError, TypeError):  # a NaN or an infinity (written as null), or a Mapping
        line = _to_json(_finite(record))  # that is no dict, a tuple key: made plain first
    return (line + "\n").encode("utf-8")


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


class FlightLogWriter:
    """Append records; `append` flushes when the last flush is `FLUSH_EVERY_S` old."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        except OSError as exc:
            raise InputError(f"{path}: cannot write the flight log: {_why(exc)}") from None
        self._last_flush_s = -math.inf
        self._pending: list[bytes] = []  # lines since the last flush
        self._bytes_on_disk = 0  # up to the end of the last complete line written
        self._records_on_disk = 0
        self._flushed_once = False
        self._ring: deque[tuple[float, bytes]] = deque()
        self._pinned: list[bytes] = []  # kept until close whatever the ring drops
        self._header = b""  # the first record, written again if the file has to be made anew
        self.records = 0
        self.records_lost = 0
        self.failure: str | None = None
        self._failure_told = False

    def append(self, record: Mapping[str, Any], now_s: float, *, pin: bool = False) -> bytes:
        """Add one record. `pin` keeps it for the final write of a degraded log even when
        the ring has moved past it (the event saying what was lost). Returns the record's
        line, its JSON and a newline (a writer that keeps it elsewhere too encodes it once)."""
        line = _encode(record)
        self.records += 1
        if self.failure is not None:
            self._keep(line, now_s, pin=pin)
            return line
        self._pending.append(line)
        if now_s - self._last_flush_s >= FLUSH_EVERY_S:
            self.flush(now_s)
        return line

    def flush(self, now_s: float) -> None:
        if self.failure is not None or self._fd < 0:
            return
        data = b"".join(self._pending)
        try:
            self._check_not_deleted()
            self._write_all(data)
        except OSError as exc:
            if not self._flushed_once:
                raise InputError(f"{self.path}: cannot write the flight log: "
                                 f"{_why(exc)}") from None
            self._degrade(exc, now_s)
            return
        self._bytes_on_disk += len(data)
        self._records_on_disk += len(self._pending)
        if not self._flushed_once:
            self._header = self._pending[0] if self._pending else b""
        self._pending.clear()
        self._flushed_once = True
        self._last_flush_s = now_s

    def close(self) -> None:
        """Flush, or for a degraded log try once to write what memory kept; then close."""
        if self._fd < 0:
            return
        if self.failure is None:
            with contextlib.suppress(InputError):  # nothing was ever written: nothing lost
                self.flush(math.inf)
        else:
            self.write_kept()
        os.close(self._fd)
        self._fd = -1

    def new_failure(self) -> str | None:
        """`failure`, the first time it is asked for after the log degraded; else None."""
        if self.failure is None or self._failure_told:
            return None
        self._failure_told = True
        return self.failure

    def unwritten(self) -> list[dict[str, Any]]:
        """The records that only memory holds (a degraded log whose final write failed)."""
        lines = [*self._pinned, *(line for _, line in self._ring)]
        return [json.loads(line) for line in lines]

    def __enter__(self) -> FlightLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_not_deleted(self) -> None:
        """A file (or folder) deleted under an open descriptor still takes writes, which
        then land nowhere: count that as a failure."""
        if os.fstat(self._fd).st_nlink == 0:
            raise OSError(errno.ENOENT, "the file was deleted")

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]

    def _degrade(self, exc: OSError, now_s: float) -> None:
        self.failure = f"{self.path}: {_why(exc)}"
        log.warning("flight log: writing failed (%s): keeping the last %g s in memory",
                    self.failure, RING_S)
        for line in self._pending:
            self._keep(line, now_s, pin=False)
        self._pending.clear()

    def _keep(self, line: bytes, now_s: float, *, pin: bool) -> None:
        if pin:
            self._pinned.append(line)
            return
        ring = self._ring
        ring.append((now_s, line))
        while ring and (now_s - ring[0][0] > RING_S or len(ring) > RING_MAX_RECORDS):
            ring.popleft()
            self.records_lost += 1

    def write_kept(self) -> None:
        """A degraded log's one attempt (at the end of the flight, and at `close` for what
        came after) to write what memory kept: after the last complete line on disk (a torn
        one is cut off), or into a new file after the header if the file was deleted."""
        data = b"".join([*self._pinned, *(line for _, line in self._ring)])
        try:
            if os.fstat(self._fd).st_nlink == 0:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fresh = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(fresh, self._fd)
                os.close(fresh)
                self.records_lost += self._records_on_disk - 1  # all but the header
                self._bytes_on_disk = 0
                data = self._header + data
            with contextlib.suppress(OSError):  # not every file can be truncated
                os.ftruncate(self._fd, self._bytes_on_disk)
            os.lseek(self._fd, self._bytes_on_disk, os.SEEK_SET)
            self._write_all(data)
        except OSError as exc:
            log.warning("flight log: the records kept in memory could not be written "
                        "either: %s", _why(exc))
            return
        self._bytes_on_disk += len(data)
        self._pinned.clear()
        self._ring.clear()


Check = Callable[[Any], bool]


@dataclass(frozen=True)
class _Optional:
    """A field that may be absent or null; when there, it must pass `spec`."""

    spec: Spec


Spec = Check | Mapping[str, "Spec"] | _Optional


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _list_of(check: Check, least: int = 0) -> Check:
    return lambda v: isinstance(v, list) and len(v) >= least and all(check(x) for x in v)


def _is(kind: type) -> Check:
    return lambda v: isinstance(v, kind) and not (kind is int and isinstance(v, bool))


_NUMBER_OR_NULL = _Optional(_number)
_POINT = _list_of(_number, least=2)
_BOX: Mapping[str, Spec] = {"x_m": _number, "y_m": _number, "width_m": _number,
                            "depth_m": _number}

# What the readers of a log (the summary, the plot, `replay`) take from each kind of record.
RECORD_FIELDS: Mapping[str, Mapping[str, Spec]] = {
    "tick": {"t_s": _number, "phase": _is(str),
             "timing": {"compute_ms": _number, "latency_ms": _NUMBER_OR_NULL,
                        "overrun": _is(bool)},
             "estimate": _Optional({"x_m": _NUMBER_OR_NULL, "y_m": _NUMBER_OR_NULL}),
             "follower": _Optional({"path_error_m": _NUMBER_OR_NULL})},
    "path": {"t_s": _number, "reason": _is(str), "waypoints": _list_of(_POINT, least=1)},
    "obstacles": {"t_s": _number,
                  "sensed": _list_of(lambda b: _problem(b, _BOX, "") is None)},
    "truth": {"t_s": _number, "x_m": _number, "y_m": _number},
    "truth_score": {"collisions": _is(int)},
    "end": {"t_s": _number, "outcome": _Optional(_is(str)), "reached": _is(bool),
            "replans": _is(int), "takeoff_t_s": _NUMBER_OR_NULL,
            "landed_t_s": _NUMBER_OR_NULL},
}


def _problem(value: Any, spec: Spec, name: str) -> str | None:
    """Why `value` does not fit `spec` (naming the field), or None when it does."""
    if isinstance(spec, _Optional):
        return None if value is None else _problem(value, spec.spec, name)
    if not isinstance(spec, Mapping):
        return None if spec(value) else f"field {name!r} is missing or of the wrong type"
    if not isinstance(value, Mapping):
        return f"field {name!r} is not an object"
    for key, inner in spec.items():
        dotted = f"{name}.{key}" if name else key
        if key not in value and not isinstance(inner, _Optional):
            return f"no field {dotted!r}"
        problem = _problem(value.get(key), inner, dotted)
        if problem is not None:
            return problem
    return None


def _no_constant(token: str) -> Any:
    raise ValueError(f"{token} is not JSON")


def read_flight_log(path: Path) -> Iterator[dict[str, Any]]:
    """Every complete record of a log; a torn last line (a crash mid-write) is skipped."""
    try:
        text = read_regular_file(path).decode("utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read flight log: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: cannot read flight log: not UTF-8 text") from None
    lines = text.split("\n")
    torn_tail = not text.endswith("\n")
    for number, line in enumerate(lines, start=1):
        if not line:
            continue
        try:
            record = json.loads(line, parse_constant=_no_constant)
        except ValueError:  # JSONDecodeError, or NaN / Infinity, which JSON does not have
            if torn_tail and number == len(lines):
                return
            raise InputError(f"{path}:{number}: not a flight-log record") from None
        yield checked_record(record, f"{path}:{number}")


def checked_record(record: Any, where: str) -> dict[str, Any]:
    """`record` when the log's readers can use it, else an InputError naming `where`."""
    if not isinstance(record, dict) or not isinstance(record.get("kind"), str):
        raise InputError(f"{where}: not a flight-log record (no 'kind')")
    problem = _problem(record, RECORD_FIELDS.get(record["kind"], {}), "")
    if problem is not None:
        raise InputError(f"{where}: a {record['kind']!r} record: {problem}")
    return record
