"""The MJPEG reader (aiohttp's client) against a hand-written HTTP/1.0 camera server
serving OpenCV-encoded JPEGs, the way mjpg-streamer does."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator

import cv2
import numpy as np
import pytest

from groundstation.errors import InputError
from groundstation.link.mjpeg import MjpegReader
from groundstation.link.mjpeg_params import MjpegParams
from groundstation.link.stamp_clock import StampClock
from groundstation.types import CameraFrame
from tests.link.mjpeg_server import MjpegServer, jpeg, sample_image

FAST = MjpegParams(connect_timeout_s=1.0, read_timeout_s=0.5, reconnect_delay_s=0.05)


async def eventually(condition: object, timeout_s: float = 3.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not (callable(condition) and condition()):
            await asyncio.sleep(0.01)


@contextlib.asynccontextmanager
async def reading(url: str, params: MjpegParams = FAST,
                  ) -> AsyncIterator[tuple[MjpegReader, list[CameraFrame]]]:
    parts: list[CameraFrame] = []
    reader = MjpegReader(url, parts.append, params)
    task = asyncio.ensure_future(reader.run())
    try:
        yield reader, parts
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


@pytest.mark.parametrize("content_length", [True, False])
async def test_parts_decode_to_grey_with_their_capture_time(content_length: bool) -> None:
    async with MjpegServer(content_length=content_length) as server, \
            reading(server.url) as (reader, parts):
        await eventually(lambda: server.clients == 1)
        images = [sample_image(seed) for seed in range(3)]
        for image in images:
            server.push(jpeg(image), stamp_s=time.time() - 0.2)
        if not content_length:
            server.push(jpeg(images[0]))  # without a length a part ends at the next one
        await eventually(lambda: len(parts) >= 3)
        frames = parts[:3]
        assert reader.counters.img_decoded == 0  # nobody looked yet
    for frame, image in zip(frames, images, strict=True):
        grey = frame.image
        assert grey is not None and grey.shape == (240, 320)
        assert np.abs(grey.astype(int) - cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)).mean() < 3.0
        assert frame.image is grey  # decoded once
        assert frame.receive_time_s - frame.capture_time_s == pytest.approx(0.2, abs=0.05)
    assert [f.sequence for f in frames] == [1, 2, 3]
    assert reader.counters.img_decoded == 3 and reader.counters.img_no_timestamp == 0


async def test_a_corrupt_part_reads_as_none_is_counted_and_the_stream_goes_on(
        caplog: pytest.LogCaptureFixture) -> None:
    good = jpeg(sample_image(1))
    async with MjpegServer() as server, reading(server.url) as (reader, parts):
        await eventually(lambda: server.clients == 1)
        server.push(b"\xff\xd8 this is not a JPEG \xff\xd9")
        server.push(good[: len(good) // 2])  # truncated
        server.push(bytes(np.random.default_rng(0).integers(0, 256, 2000, dtype=np.uint8)))
        server.push(good)
        await eventually(lambda: len(parts) == 4)
        server.push(jpeg(sample_image(2)))
        await eventually(lambda: len(parts) == 5)  # the stream went on
        decoded = await asyncio.to_thread(lambda: [p.image for p in parts[:4]])
    assert decoded[:3] == [None, None, None] and decoded[3] is not None
    assert reader.counters.img_decode_fail == 3 and reader.counters.img_decoded == 1
    assert sum("not a readable JPEG" in r.getMessage() for r in caplog.records) == 1


async def test_a_dropped_connection_reconnects() -> None:
    async with MjpegServer() as server, reading(server.url) as (reader, parts):
        await eventually(lambda: server.clients == 1)
        server.push(jpeg(sample_image(1)))
        await eventually(lambda: len(parts) == 1)
        server.drop_clients()
        await eventually(lambda: server.clients == 1 and server.connections == 2)
        server.push(jpeg(sample_image(2)))
        await eventually(lambda: len(parts) == 2)
    assert reader.counters.video_disconnects >= 1
    assert reader.counters.video_connects == 2


async def test_a_stalled_stream_reconnects() -> None:
    async with MjpegServer() as server, reading(server.url) as (reader, _):
        await eventually(lambda: server.connections == 1)
        await eventually(lambda: server.connections >= 2, timeout_s=2.0)  # 0.5 s read timeout
    assert reader.counters.video_disconnects >= 1


async def test_a_missing_timestamp_uses_the_receive_time_and_is_counted() -> None:
    async with MjpegServer() as server, reading(server.url) as (reader, parts):
        await eventually(lambda: server.clients == 1)
        server.push(jpeg(sample_image(1)), stamp_s=time.time() - 3600)  # implausible
        await eventually(lambda: len(parts) == 1)
    assert parts[0].capture_time_s == parts[0].receive_time_s
    assert reader.counters.img_no_timestamp == 1


async def test_an_http_error_is_counted_and_retried() -> None:
    hits = 0

    async def not_found(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        nonlocal hits
        hits += 1
        await reader.readuntil(b"\r\n\r\n")
        writer.write(b"HTTP/1.0 404 Not Found\r\nContent-Type: text/plain\r\n\r\nno")
        await writer.drain()
        writer.close()

    server = await asyncio.start_server(not_found, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    try:
        async with reading(f"http://127.0.0.1:{port}/cam") as (reader, _):
            await eventually(lambda: hits >= 3)
        assert reader.counters.video_bad_response >= 3
    finally:
        server.close()
        await server.wait_closed()


def test_only_http_urls() -> None:
    with pytest.raises(InputError, match="http://"):
        MjpegReader("rtsp://127.0.0.1/cam", lambda part: None)


def test_stamps_in_unix_time_and_on_the_vehicle_clock() -> None:
    stamps = StampClock(max_age_s=5.0)
    now_local, now_unix = 500.0, 1.7e9
    assert stamps.to_local(now_unix - 0.25, now_local, now_unix) == pytest.approx(499.75)
    assert stamps.to_local(12.0, now_local, now_unix) is None  # boot clock, no sync yet
    for trip_s in (0.004, 0.001, 0.009):  # the fastest trip sets the offset
        stamps.observe(10.0, 490.0 + trip_s)
    assert stamps.to_local(19.5, now_local, now_unix) == pytest.approx(499.501)
    assert stamps.to_local(now_unix + 10, now_local, now_unix) is None  # in the future
    assert stamps.to_local(now_unix - 60, now_local, now_unix) is None  # too old
    assert stamps.to_local(float("nan"), now_local, now_unix) is None
    stamps.observe(0.5, 499.0)  # the vehicle rebooted: its clock started again
    assert stamps.to_local(0.9, now_local, now_unix) == pytest.approx(499.4)
