"""A small MJPEG-over-HTTP server for tests: serves the parts it is given to every client."""

from __future__ import annotations

import asyncio
import contextlib
import time

import cv2
import numpy as np
from numpy.typing import NDArray


def jpeg(image: NDArray[np.uint8], quality: int = 90) -> bytes:
    """A real JPEG of `image`, encoded by OpenCV."""
    ok, encoded = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return bytes(encoded.tobytes())


def sample_image(seed: int, shape: tuple[int, int] = (240, 320)) -> NDArray[np.uint8]:
    """A smooth, recognisable BGR image (a gradient with a bright square at a seeded place)."""
    h, w = shape
    image = np.zeros((h, w, 3), np.uint8)
    image[:, :, 0] = np.linspace(0, 255, w, dtype=np.uint8)[None, :]
    image[:, :, 1] = np.linspace(0, 255, h, dtype=np.uint8)[:, None]
    rng = np.random.default_rng(seed)
    y, x = int(rng.integers(0, h - 40)), int(rng.integers(0, w - 40))
    image[y:y + 40, x:x + 40] = 255
    return image


class MjpegServer:
    """`multipart/x-mixed-replace` on 127.0.0.1; `push()` sends one part to every client."""

    def __init__(self, *, boundary: str = "gsframe", content_length: bool = True) -> None:
        self.boundary = boundary
        self.content_length = content_length
        self.connections = 0
        self._writers: set[asyncio.StreamWriter] = set()
        self._server: asyncio.Server | None = None
        self._handlers: set[asyncio.Task[None]] = set()

    @property
    def url(self) -> str:
        assert self._server is not None
        port = self._server.sockets[0].getsockname()[1]
        return f"http://127.0.0.1:{port}/bottom.mjpg"

    async def __aenter__(self) -> MjpegServer:
        self._server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.drop_clients()
        assert self._server is not None
        self._server.close()
        await self._server.wait_closed()
        async with asyncio.timeout(2.0):  # aborted connections end their handlers
            while self._handlers:
                await asyncio.sleep(0.01)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._handlers.add(task)
        try:
            await reader.readuntil(b"\r\n\r\n")
            if self._server is None or not self._server.is_serving():
                return
            writer.write(b"HTTP/1.0 200 OK\r\nServer: test\r\nContent-Type: "
                         b"multipart/x-mixed-replace; boundary=" + self.boundary.encode()
                         + b"\r\n\r\n")
            await writer.drain()
            self.connections += 1
            self._writers.add(writer)
            await reader.read()  # until the client or drop_clients() closes it
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            self._writers.discard(writer)
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()
            self._handlers.discard(task)

    @property
    def clients(self) -> int:
        return len(self._writers)

    def push(self, data: bytes, stamp_s: float | None = None) -> None:
        """Send `data` stamped `stamp_s` (any clock; default: now, Unix time)."""
        stamp = time.time() if stamp_s is None else stamp_s
        head = (f"--{self.boundary}\r\nContent-Type: image/jpeg\r\n"
                f"X-Timestamp: {stamp:.6f}\r\n")
        if self.content_length:
            head += f"Content-Length: {len(data)}\r\n"
        part = head.encode() + b"\r\n" + data + b"\r\n"
        for writer in list(self._writers):
            writer.write(part)

    def drop_clients(self) -> None:
        """Cut every connection (the reader must reconnect)."""
        for writer in list(self._writers):
            writer.transport.abort()
        self._writers.clear()
