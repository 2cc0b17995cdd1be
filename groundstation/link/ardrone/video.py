"""The AR.Drone 2.0's video on TCP 5555: PaVE frames of H.264, decoded into `CameraFrame`s.

An asyncio TCP client around the pure codecs: `PaveSplitter` cuts the byte stream into
frames, `H264Decoder` turns them into grey images (starting at an IDR, and waiting for the
next one after a gap), and each image becomes a grey `CameraFrame` (all the detector reads).
Every frame is decoded as it arrives: H.264 P frames need their predecessors, so there is
nothing to skip lazily. The decoding runs in a worker thread (PyAV lets go of the GIL while
it decodes), one frame after the other, so the event loop only splits and publishes.

Capture times: a PaVE timestamp is the drone's boot clock in milliseconds. `StampClock`
maps it onto the ground station's clock with the offset learnt from the navdata time
option (the link feeds it), both taken modulo 2,048 s (`drone_clock_s`). A frame whose
stamp cannot be mapped (no navdata time yet, a stamp from the future or older than
`max_timestamp_age_s`, the few frames around a wrap of the drone's clock) gets its receive
time instead and is counted in `img_no_timestamp`.

Given `traffic` (the adapter's raw-traffic recorder), each PaVE frame's header goes to it as
JSON (stream `"video"`) with the time it was split out of the stream, before decoding.

When the connection cannot be made, drops, or stalls for `read_timeout_s`, the reader counts
it, throws away the partial frame and the decoder's state, waits `reconnect_delay_s` and
connects again; it stops only when cancelled.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields

import numpy as np
from numpy.typing import NDArray

from groundstation.link.ardrone.options import drone_clock_s
from groundstation.link.ardrone.pave import PaveFrame, PaveSplitter
from groundstation.link.h264 import H264Decoder
from groundstation.link.stamp_clock import StampClock
from groundstation.types import CameraFrame

log = logging.getLogger(__name__)

READ_CHUNK_BYTES = 1 << 16

# The link's raw-traffic recorder (`ardrone.adapter`'s module note): the stream ("at",
# "navdata", "video"), the bytes, and when they went out or came in (Unix time, ns).
TrafficRecorder = Callable[[str, bytes, int], None]


@dataclass(slots=True)
class VideoCounters:
    video_connects: int = 0
    video_connect_failures: int = 0  # refused or timed out
    video_disconnects: int = 0  # dropped or stalled streams (each one reconnects)
    img_no_timestamp: int = 0  # stamped with the receive time instead
    frames_published: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class PaveVideoReader:
    """Reads host:port until cancelled and hands each decoded frame to `on_frame`."""

    def __init__(
        self,
        host: str,
        port: int,
        on_frame: Callable[[CameraFrame], None],
        stamps: StampClock,
        *,
        connect_timeout_s: float,
        read_timeout_s: float,
        reconnect_delay_s: float,
        traffic: TrafficRecorder | None = None,
    ) -> None:
        self.host, self.port = host, port
        self._on_frame = on_frame
        self._stamps = stamps
        self._connect_timeout_s = connect_timeout_s
        self._read_timeout_s = read_timeout_s
        self._reconnect_delay_s = reconnect_delay_s
        self._traffic = traffic
        self.counters = VideoCounters()
        self.splitter = PaveSplitter()
        self.decoder = H264Decoder()

    def all_counters(self) -> dict[str, int]:
        """The reader's counters with the splitter's (`pave_*`) and the decoder's (`h264_*`)."""
        splitter = {f"pave_{f.name}": getattr(self.splitter.counters, f.name)
                    for f in fields(self.splitter.counters)}
        decoder = {f"h264_{f.name}": getattr(self.decoder.counters, f.name)
                   for f in fields(self.decoder.counters)}
        return self.counters.as_dict() | splitter | decoder

    async def run(self) -> None:
        while True:
            try:
                async with asyncio.timeout(self._connect_timeout_s):
                    reader, writer = await asyncio.open_connection(self.host, self.port)
            except (OSError, TimeoutError) as exc:
                self.counters.video_connect_failures += 1
                if self.counters.video_connect_failures == 1:
                    log.warning("AR.Drone video tcp %s:%d: %s; retrying", self.host, self.port,
                                exc)
            else:
                self.counters.video_connects += 1
                try:
                    await self._read(reader)
                finally:
                    writer.close()
                    with contextlib.suppress(OSError):
                        await writer.wait_closed()
                self.counters.video_disconnects += 1
                self.splitter.reset()
                self.decoder.reset()
            await asyncio.sleep(self._reconnect_delay_s)

    async def _read(self, reader: asyncio.StreamReader) -> None:
        """Until the stream ends, breaks or stalls."""
        loop = asyncio.get_running_loop()
        while True:
            try:
                async with asyncio.timeout(self._read_timeout_s):
                    chunk = await reader.read(READ_CHUNK_BYTES)
            except (OSError, TimeoutError) as exc:
                log.info("AR.Drone video stream broke (%s); reconnecting", exc or "stalled")
                return
            if not chunk:
                log.info("AR.Drone video stream closed by the drone; reconnecting")
                return
            for frame in self.splitter.feed(chunk):
                receive_time_s = loop.time()
                if self._traffic is not None:
                    self._traffic("video", json.dumps(asdict(frame.header)).encode(),
                                  time.time_ns())
                # Awaited before the next frame: the decoder's state stays in one order.
                images = await asyncio.to_thread(self.decoder.decode, frame)
                if images:
                    self._publish(frame, images, receive_time_s)

    def _publish(self, frame: PaveFrame, images: list[NDArray[np.uint8]],
                 receive_time_s: float) -> None:
        stamp_s = drone_clock_s(frame.header.timestamp_ms / 1000.0)
        capture = self._stamps.to_local(stamp_s, receive_time_s, time.time())
        if capture is None:
            self.counters.img_no_timestamp += 1
            capture = receive_time_s
        for grey in images:
            self.counters.frames_published += 1
            self._on_frame(CameraFrame(grey, capture, receive_time_s, frame.header.frame_number))
