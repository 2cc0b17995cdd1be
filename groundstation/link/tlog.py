"""MAVLink telemetry log (.tlog): every frame of the link, both directions.

A record is an 8-byte big-endian Unix time in microseconds, then the raw frame; no header,
no direction flag (the source system id tells the ground station's frames from the
vehicle's). This is MAVProxy's format, which pymavlink's `mavutil.mavlink_connection(path)`
reads. The file is flushed at least every `flush_period_s`, so a crash loses at most that
much.
"""

from __future__ import annotations

import struct
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, Self

from groundstation.errors import InputError

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append-only .tlog writer; times come in as arguments (Unix seconds)."""

    def __init__(self, path: str | Path, *, flush_period_s: float = 0.1) -> None:
        self.path = Path(path)
        try:
            self._file: BinaryIO = self.path.open("ab")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write the tlog: {exc.strerror or exc}") from None
        self._flush_period_s = flush_period_s
        self._last_flush_s = -float("inf")
        self.records = 0

    def write(self, frame: bytes, unix_time_s: float) -> None:
        """Append one frame received or sent at `unix_time_s`."""
        self._file.write(_STAMP.pack(int(unix_time_s * 1e6)) + frame)
        self.records += 1
        if unix_time_s - self._last_flush_s >= self._flush_period_s:
            self.flush(unix_time_s)

    def flush(self, unix_time_s: float) -> None:
        """Write out what is buffered (also called by the link when it goes quiet)."""
        self._file.flush()
        self._last_flush_s = unix_time_s

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
