"""MJPEG camera reader: `multipart/x-mixed-replace` streams over aiohttp's HTTP client.

The server sends one JPEG per part; a part may carry `Content-Length` and `X-Timestamp`
(the capture time in seconds, as a decimal), which `StampClock` turns into the ground
station's monotonic clock: Unix time (mjpg-streamer's convention) or the vehicle's boot
clock (sim_bridge's, that of MAVLink's time_boot_ms). Parts without a usable timestamp are
stamped with their receive time and counted. When the stream drops, stalls for
`read_timeout_s` or goes wrong, the reader counts it and reconnects; it only stops when
cancelled. Each part becomes a `CameraFrame` holding the JPEG's bytes: it is decoded (to
grey, all the detector reads) by whoever first looks at its image, so on the localization
worker's thread rather than the event loop, and never for a frame overwritten unread.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, fields
from urllib.parse import urlsplit

import aiohttp
import cv2
import numpy as np
from aiohttp.http_exceptions import HttpProcessingError
from numpy.typing import NDArray

from groundstation.errors import InputError
from groundstation.link.mjpeg_params import MjpegParams
from groundstation.link.stamp_clock import StampClock
from groundstation.types import CameraFrame

log = logging.getLogger(__name__)

_JPEG_START = b"\xff\xd8"
_JPEG_END = b"\xff\xd9"
MJPEG_TYPE = "multipart/x-mixed-replace"


@dataclass(slots=True)
class MjpegCounters:
    video_connects: int = 0
    video_disconnects: int = 0  # dropped, stalled or broken streams (each one reconnects)
    video_bad_response: int = 0  # not a 200 multipart/x-mixed-replace answer
    img_parts: int = 0
    img_no_timestamp: int = 0  # missing, unreadable or implausible X-Timestamp
    img_decoded: int = 0  # counted where the frame is decoded (the localization worker)
    img_decode_fail: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class _StreamError(Exception):
    """The stream is unusable as sent; reconnect."""


def _check_url(url: str) -> None:
    parts = urlsplit(url)
    if parts.scheme != "http" or not parts.hostname:
        raise InputError(f"camera stream {url!r}: expected an http://HOST[:PORT]/PATH URL")
    try:
        _ = parts.port  # urlsplit checks the port when asked for it
    except ValueError:
        raise InputError(f"camera stream {url!r}: bad port") from None


def _boundary(content_type: str) -> str | None:
    """The boundary of an MJPEG Content-Type, None if it is not one."""
    kind, _, params = content_type.partition(";")
    if kind.strip().lower() != MJPEG_TYPE:
        return None
    for param in params.split(";"):
        name, _, value = param.strip().partition("=")
        if name.lower() == "boundary" and value.strip('"'):
            # Some cameras put the delimiter's dashes in the header already.
            return value.strip('"').removeprefix("--")
    return None


class MjpegReader:
    """Reads one MJPEG URL for ever, handing each part to `on_frame` as it completes."""

    def __init__(self, url: str, on_frame: Callable[[CameraFrame], None],
                 params: MjpegParams | None = None, stamps: StampClock | None = None,
                 now: Callable[[], float] = time.monotonic) -> None:
        """`now`: the receiving side's monotonic clock (a link's lockstep clock too)."""
        _check_url(url)
        self.url = url
        self._now = now
        self._on_frame = on_frame
        self.params = params or MjpegParams()
        self._stamps = stamps or StampClock(max_age_s=self.params.max_timestamp_age_s)
        self.counters = MjpegCounters()
        self._sequence = 0

    async def run(self) -> None:
        """Connect, read, reconnect on any failure; returns only by cancellation."""
        p = self.params
        timeout = aiohttp.ClientTimeout(total=None, connect=p.connect_timeout_s,
                                        sock_read=p.read_timeout_s)
        async with aiohttp.ClientSession(timeout=timeout, auto_decompress=False) as session:
            while True:
                try:
                    await self._read_stream(session)
                except _StreamError as exc:
                    self.counters.video_bad_response += 1
                    log.warning("camera %s: %s", self.url, exc)
                except (aiohttp.ClientError, HttpProcessingError, OSError, EOFError,
                        TimeoutError, ValueError) as exc:
                    self.counters.video_disconnects += 1
                    log.info("camera %s: stream lost (%s), reconnecting", self.url,
                             type(exc).__name__)
                await asyncio.sleep(p.reconnect_delay_s)

    async def _read_stream(self, session: aiohttp.ClientSession) -> None:
        async with session.get(self.url, headers={"Accept": MJPEG_TYPE}) as response:
            content_type = response.headers.get("Content-Type", "")
            if response.status != 200:
                raise _StreamError(f"answered {response.status} {response.reason}")
            boundary = _boundary(content_type)
            if boundary is None:
                raise _StreamError(f"not an MJPEG stream (Content-Type {content_type!r})")
            self.counters.video_connects += 1
            parts = aiohttp.MultipartReader(
                {"Content-Type": f'{MJPEG_TYPE}; boundary="{boundary}"'}, response.content,
                client_max_size=self.params.max_part_bytes)
            while (part := await parts.next()) is not None:
                if not isinstance(part, aiohttp.BodyPartReader):
                    raise ValueError("a nested multipart part")
                data = bytes(await part.read())
                self._deliver(data, part.headers.get("X-Timestamp"))
        raise EOFError("the server ended the stream")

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
        decode = functools.partial(self._decode, data, self._sequence)
        self._on_frame(CameraFrame(decode, capture_s, receive_s, self._sequence))

    def _decode(self, data: bytes, sequence: int) -> NDArray[np.uint8] | None:
        """The JPEG as grey; a broken one is counted, logged (the first) and gives None."""
        data = data.rstrip(b"\r\n")
        image: NDArray[np.uint8] | None = None
        if data.startswith(_JPEG_START) and data.endswith(_JPEG_END):  # not cut short
            # IMREAD_GRAYSCALE always gives 8-bit grey; the stubs cannot know that.
            image = typing.cast("NDArray[np.uint8] | None", cv2.imdecode(
                np.frombuffer(data, np.uint8), cv2.IMREAD_GRAYSCALE))
        if image is None or image.size == 0:
            self.counters.img_decode_fail += 1
            if self.counters.img_decode_fail == 1:
                log.warning("camera %s: frame %d is not a readable JPEG (%d bytes); broken "
                            "frames are counted in img_decode_fail", self.url, sequence,
                            len(data))
            return None
        self.counters.img_decoded += 1
        return image
