"""MJPEG camera reader: an asyncio HTTP client for `multipart/x-mixed-replace` streams.

The server sends one JPEG per part; a part may carry `Content-Length` (read exactly) and
`X-Timestamp` (the capture time in seconds, as a decimal), which `StampClock` turns into the
ground station's monotonic clock: Unix time (mjpg-streamer's convention) or the vehicle's
boot clock (sim_bridge's, that of MAVLink's time_boot_ms). Parts without a usable timestamp
are stamped with their receive time and counted. The request is HTTP/1.0, so the server
sends the stream as it is (no chunked encoding). When the stream drops, stalls for
`read_timeout_s` or goes wrong, the reader counts it and reconnects; it only stops when
cancelled. JPEG decoding happens later, on the consumer's side (`decode_part`), so parts that
are overwritten before anyone looks at them are never decoded.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, fields
from urllib.parse import urlsplit

import cv2
import numpy as np
from numpy.typing import NDArray

from groundstation.config import require
from groundstation.errors import InputError
from groundstation.link.stamp_clock import StampClock
from groundstation.types import CameraFrame

log = logging.getLogger(__name__)

_JPEG_START = b"\xff\xd8"
_JPEG_END = b"\xff\xd9"


@dataclass(frozen=True, slots=True)
class MjpegParams:
    connect_timeout_s: float = 3.0
    read_timeout_s: float = 2.0  # no data for this long: the stream is dead, reconnect
    reconnect_delay_s: float = 0.5
    max_part_bytes: int = 4 * 1024 * 1024
    max_timestamp_age_s: float = 5.0  # an X-Timestamp older than this (clock skew) is refused

    def __post_init__(self) -> None:
        for key in ("connect_timeout_s", "read_timeout_s", "reconnect_delay_s",
                    "max_timestamp_age_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        require(self.max_part_bytes > 0, "max_part_bytes", "must be positive")


@dataclass(frozen=True, slots=True)
class JpegPart:
    """One undecoded part, stamped on the ground station's monotonic clock."""

    data: bytes
    capture_time_s: float
    receive_time_s: float
    sequence: int


@dataclass(slots=True)
class MjpegCounters:
    video_connects: int = 0
    video_disconnects: int = 0  # dropped, stalled or broken streams (each one reconnects)
    video_bad_response: int = 0  # not a 200 multipart/x-mixed-replace answer
    img_parts: int = 0
    img_no_timestamp: int = 0  # missing, unreadable or implausible X-Timestamp
    img_decoded: int = 0
    img_decode_fail: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class _StreamError(Exception):
    """The stream is unusable as sent; reconnect."""


def _split_url(url: str) -> tuple[str, int, str]:
    parts = urlsplit(url)
    if parts.scheme != "http" or not parts.hostname:
        raise InputError(f"camera stream {url!r}: expected an http://HOST[:PORT]/PATH URL")
    try:
        port = parts.port or 80
    except ValueError:
        raise InputError(f"camera stream {url!r}: bad port") from None
    path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
    return parts.hostname, port, path


def _headers(block: bytes) -> dict[str, str]:
    headers: dict[str, str] = {}
    for line in block.decode("latin-1").splitlines():
        name, sep, value = line.partition(":")
        if sep:
            headers[name.strip().lower()] = value.strip()
    return headers


class MjpegReader:
    """Reads one MJPEG URL for ever, handing each part to `on_part` as it completes."""

    def __init__(self, url: str, on_part: Callable[[JpegPart], None],
                 params: MjpegParams | None = None, stamps: StampClock | None = None,
                 now: Callable[[], float] = time.monotonic) -> None:
        """`now`: the receiving side's monotonic clock (a link's lockstep clock too)."""
        self.url = url
        self._now = now
        self._host, self._port, self._path = _split_url(url)
        self._on_part = on_part
        self.params = params or MjpegParams()
        self._stamps = stamps or StampClock(max_age_s=self.params.max_timestamp_age_s)
        self.counters = MjpegCounters()
        self._sequence = 0

    async def run(self) -> None:
        """Connect, read, reconnect on any failure; returns only by cancellation."""
        while True:
            try:
                await self._read_stream()
            except _StreamError as exc:
                self.counters.video_bad_response += 1
                log.warning("camera %s: %s", self.url, exc)
            except (OSError, EOFError, TimeoutError, asyncio.IncompleteReadError,
                    asyncio.LimitOverrunError, ValueError) as exc:
                self.counters.video_disconnects += 1
                log.info("camera %s: stream lost (%s), reconnecting", self.url,
                         type(exc).__name__)
            await asyncio.sleep(self.params.reconnect_delay_s)

    async def _read_stream(self) -> None:
        async with asyncio.timeout(self.params.connect_timeout_s):
            reader, writer = await asyncio.open_connection(
                self._host, self._port, limit=self.params.max_part_bytes + 4096)
        try:
            writer.write(f"GET {self._path} HTTP/1.0\r\nHost: {self._host}\r\n"
                         "Accept: multipart/x-mixed-replace\r\n\r\n".encode("latin-1"))
            boundary = await self._read_response_head(reader)
            self.counters.video_connects += 1
            delimiter = b"--" + boundary
            delimiter_read = False
            while True:
                delimiter_read = await self._read_part(reader, delimiter, delimiter_read)
        finally:
            writer.close()
            with contextlib.suppress(OSError):
                await writer.wait_closed()

    async def _read(self, reader: asyncio.StreamReader, until: bytes) -> bytes:
        async with asyncio.timeout(self.params.read_timeout_s):
            return await reader.readuntil(until)

    async def _read_response_head(self, reader: asyncio.StreamReader) -> bytes:
        head = await self._read(reader, b"\r\n\r\n")
        status, _, rest = head.partition(b"\r\n")
        words = status.split()
        if len(words) < 2 or not words[0].startswith(b"HTTP/") or words[1] != b"200":
            raise _StreamError(f"answered {status.decode('latin-1', 'replace')!r}")
        content_type = _headers(rest).get("content-type", "")
        kind, _, params = content_type.partition(";")
        boundary = ""
        for param in params.split(";"):
            name, _, value = param.strip().partition("=")
            if name.lower() == "boundary":
                boundary = value.strip('"')
        if kind.strip().lower() != "multipart/x-mixed-replace" or not boundary:
            raise _StreamError(f"not an MJPEG stream (Content-Type {content_type!r})")
        # Some cameras put the dashes in the header already; the delimiter has them once.
        return boundary.removeprefix("--").encode("latin-1")

    async def _read_part(self, reader: asyncio.StreamReader, delimiter: bytes,
                         delimiter_read: bool) -> bool:
        """Read one part; True when its body ended on the next delimiter (already read)."""
        if delimiter_read:
            line = delimiter + await self._read(reader, b"\n")
        else:
            line = await self._read(reader, b"\n")
            while not line.strip().startswith(delimiter):  # preamble, CRLF after a body
                line = await self._read(reader, b"\n")
        if line.strip() == delimiter + b"--":
            raise EOFError("the server ended the stream")
        header_lines = []
        line = await self._read(reader, b"\n")
        while line.strip():
            header_lines.append(line)
            line = await self._read(reader, b"\n")
        headers = _headers(b"".join(header_lines))
        length_text = headers.get("content-length")
        if length_text is None:
            # No length: the body runs up to the next delimiter.
            body = await self._read(reader, b"\r\n" + delimiter)
            self._deliver(body[: -len(delimiter) - 2], headers.get("x-timestamp"))
            return True
        length = int(length_text)
        if not 0 < length <= self.params.max_part_bytes:
            raise ValueError(f"part of {length} bytes")
        async with asyncio.timeout(self.params.read_timeout_s):
            data = await reader.readexactly(length)
        self._deliver(data, headers.get("x-timestamp"))
        return False

    def _deliver(self, data: bytes, stamp: str | None) -> None:
        receive_s = self._now()
        capture_s = None
        if stamp is not None:
            with contextlib.suppress(ValueError):
                capture_s = self._stamps.to_local(float(stamp), receive_s, time.time())
        if capture_s is None:
            self.counters.img_no_timestamp += 1
            capture_s = receive_s
        self.counters.img_parts += 1
        self._sequence += 1
        self._on_part(JpegPart(data, capture_s, receive_s, self._sequence))

    def decode_part(self, part: JpegPart) -> CameraFrame | None:
        """Decode one part to a BGR frame; a broken JPEG is counted and gives None."""
        data = part.data.rstrip(b"\r\n")
        image: NDArray[np.uint8] | None = None
        if data.startswith(_JPEG_START) and data.endswith(_JPEG_END):
            # IMREAD_COLOR always gives 8-bit BGR; the stubs cannot know that.
            image = typing.cast("NDArray[np.uint8] | None",
                                cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))
        if image is None or image.size == 0:
            self.counters.img_decode_fail += 1
            return None
        self.counters.img_decoded += 1
        return CameraFrame(image, part.capture_time_s, part.receive_time_s, part.sequence)
