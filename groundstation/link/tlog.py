"""MAVLink telemetry log (.tlog): every frame of the link, both directions.

A record is an 8-byte big-endian Unix time in microseconds, then the raw frame; no header,
no direction flag (the source system id tells the ground station's frames from the
vehicle's). This is MAVProxy's format, which pymavlink's `mavutil.mavlink_connection(path)`
reads. The file is flushed at least every `flush_period_s`, so a crash loses at most that
much.

The writer is called from the datagram callback, so it never raises there: the first write
that fails (a full disk, EIO, `/dev/full`) is logged once, kept in `failure`, and the log
stops; `frames_lost` counts the frames not written from then on (reliability plan, R15).
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import struct
from pathlib import Path
from types import TracebackType
from typing import BinaryIO, Self

from groundstation.errors import InputError

log = logging.getLogger(__name__)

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
        self.frames_lost = 0
        self.failure: str | None = None

    def write(self, frame: bytes, unix_time_s: float) -> None:
        """Append one frame received or sent at `unix_time_s`."""
        if self.failure is not None:
            self.frames_lost += 1
            return
        try:
            self._file.write(_STAMP.pack(int(unix_time_s * 1e6)) + frame)
        except OSError as exc:
            self._stop(exc)
            self.frames_lost += 1
            return
        self.records += 1
        if unix_time_s - self._last_flush_s >= self._flush_period_s:
            self.flush(unix_time_s)

    def flush(self, unix_time_s: float) -> None:
        """Write out what is buffered (also called by the link when it goes quiet)."""
        if self.failure is not None:
            return
        try:
            self._file.flush()
            if os.fstat(self._file.fileno()).st_nlink == 0:  # writes would land nowhere
                raise OSError(errno.ENOENT, "the file was deleted")
        except OSError as exc:
            self._stop(exc)
            return
        self._last_flush_s = unix_time_s

    def counters(self) -> dict[str, int]:
        return {"tlog_frames": self.records, "tlog_frames_lost": self.frames_lost}

    def close(self) -> None:
        with contextlib.suppress(OSError):  # what is buffered of a failed log is lost anyway
            self._file.close()

    def _stop(self, exc: OSError) -> None:
        self.failure = f"{self.path}: {exc.strerror or exc}"
        log.warning("tlog: writing failed (%s): the .tlog stops here", self.failure)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
