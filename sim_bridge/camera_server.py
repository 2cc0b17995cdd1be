"""The bottom camera over HTTP as MJPEG, the way companion-computer camera servers serve it.

    GET /stream.mjpg   multipart/x-mixed-replace; boundary=frame, one JPEG per part with
                       Content-Type, Content-Length, X-Timestamp (capture time in seconds on
                       the vehicle clock, as MAVLink time_boot_ms / 1000) and X-Frame-Index
    GET /snapshot.jpg  the latest frame as one JPEG (same headers)

Frames are rendered at `frame_rate_hz` on the emulator's timeline (`next_due_s` / `pump`),
only while someone watches. Each client holds the latest frame only: a slow reader skips
frames (counted) and never makes the others or the emulator wait.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from dataclasses import dataclass

from sim_bridge.camera import encode_jpeg
from sim_bridge.drone import SimDrone

BOUNDARY = "frame"
REQUEST_TIMEOUT_S = 5.0
MAX_HEADER_LINES = 64
STREAM_PATH = "/stream.mjpg"
SNAPSHOT_PATH = "/snapshot.jpg"


@dataclass(frozen=True, slots=True)
class EncodedFrame:
    t_s: float
    index: int
    jpeg: bytes

    def part_headers(self) -> bytes:
        return (
            f"Content-Type: image/jpeg\r\nContent-Length: {len(self.jpeg)}\r\n"
            f"X-Timestamp: {self.t_s:.6f}\r\nX-Frame-Index: {self.index}\r\n"
        ).encode("ascii")


class _Client:
    def __init__(self) -> None:
        self.latest: EncodedFrame | None = None
        self.ready = asyncio.Event()
        self.skipped = 0

    def offer(self, frame: EncodedFrame) -> None:
        if self.ready.is_set():
            self.skipped += 1
        self.latest = frame
        self.ready.set()


class MjpegServer:
    """Serves `sim.camera` frames; a `Scheduled` adapter for the runner."""

    def __init__(self, sim: SimDrone) -> None:
        if sim.camera is None:
            raise ValueError("the drone has no camera")
        self.sim = sim
        self._camera = sim.camera
        self._period_s = 1.0 / self._camera.params.frame_rate_hz
        self._next_k = math.ceil(sim.time_s / self._period_s - 1e-9)
        self._clients: set[_Client] = set()
        self._tasks: set[asyncio.Task[None]] = set()
        self._server: asyncio.Server | None = None
        self.latest: EncodedFrame | None = None
        self.frames_encoded = 0
        self.bad_requests = 0

    # ----- the runner's side -----------------------------------------------------------------

    def next_due_s(self) -> float:
        return self._next_k * self._period_s

    def pump(self, t_s: float) -> None:
        self._next_k = max(self._next_k + 1, math.floor(t_s / self._period_s + 1e-9) + 1)
        if self._clients:  # nobody watching: render nothing
            self.render_now()

    def render_now(self) -> EncodedFrame | None:
        """Render, encode and hand out the frame at the sim's present (None if dropped)."""
        frame = self.sim.capture_frame()
        if frame is None:
            return None
        encoded = EncodedFrame(
            frame.t_s, frame.index, encode_jpeg(frame.image, self._camera.params.jpeg_quality)
        )
        self.frames_encoded += 1
        self.latest = encoded
        for client in self._clients:
            client.offer(encoded)
        return encoded

    # ----- HTTP ------------------------------------------------------------------------------

    async def start(self, host: str, port: int) -> None:
        """Listen on host:port (0: any free port). OSError if the port is busy."""
        self._server = await asyncio.start_server(self._serve, host, port)

    @property
    def address(self) -> tuple[str, int]:
        assert self._server is not None
        host, port = self._server.sockets[0].getsockname()[:2]
        return str(host), int(port)

    @property
    def stream_uri(self) -> str:
        host, port = self.address
        return f"http://{host}:{port}{STREAM_PATH}"

    @property
    def watchers(self) -> int:
        """Clients waiting for frames now."""
        return len(self._clients)

    @property
    def skipped_frames(self) -> int:
        return sum(c.skipped for c in self._clients)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for task in list(self._tasks):
            task.cancel()
        for task in list(self._tasks):
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self._server is not None:
            await self._server.wait_closed()

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._tasks.add(task)
        try:
            path = await self._read_request(reader)
            if path is None:
                self.bad_requests += 1
                await self._reply(writer, "400 Bad Request", b"bad request\n")
            elif path == STREAM_PATH:
                await self._stream(writer)
            elif path == SNAPSHOT_PATH:
                await self._snapshot(writer)
            else:
                await self._reply(writer, "404 Not Found", b"try " + STREAM_PATH.encode() + b"\n")
        except (ConnectionError, TimeoutError):
            pass  # the client went away or never finished its request
        except asyncio.CancelledError:
            # close() cancels the handlers; ending normally keeps asyncio's stream machinery
            # from logging the cancellation as an error.
            pass
        finally:
            self._tasks.discard(task)
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()

    async def _read_request(self, reader: asyncio.StreamReader) -> str | None:
        """The path of a `GET path HTTP/1.x` request, or None if it is anything else."""
        async with asyncio.timeout(REQUEST_TIMEOUT_S):
            try:
                line = (await reader.readline()).decode("latin-1")
                for _ in range(MAX_HEADER_LINES):
                    header = await reader.readline()
                    if header in (b"\r\n", b"\n", b""):
                        break
                else:
                    return None
            except (asyncio.LimitOverrunError, ValueError):
                return None
        parts = line.split()
        if len(parts) != 3 or parts[0] != "GET" or not parts[2].startswith("HTTP/1."):
            return None
        return parts[1].split("?", 1)[0]

    async def _reply(self, writer: asyncio.StreamWriter, status: str, body: bytes) -> None:
        writer.write(
            f"HTTP/1.1 {status}\r\nContent-Type: text/plain\r\nContent-Length: {len(body)}\r\n"
            "Connection: close\r\n\r\n".encode("ascii")
            + body
        )
        await writer.drain()

    async def _stream(self, writer: asyncio.StreamWriter) -> None:
        head = (
            "HTTP/1.1 200 OK\r\n"
            f"Content-Type: multipart/x-mixed-replace; boundary={BOUNDARY}\r\n"
            "Cache-Control: no-cache, no-store\r\nPragma: no-cache\r\nConnection: close\r\n\r\n"
        )
        writer.write(head.encode("ascii"))
        await writer.drain()
        client = _Client()
        self._clients.add(client)
        try:
            while True:
                await client.ready.wait()
                client.ready.clear()
                frame = client.latest
                assert frame is not None
                writer.write(
                    f"--{BOUNDARY}\r\n".encode("ascii")
                    + frame.part_headers()
                    + b"\r\n"
                    + frame.jpeg
                    + b"\r\n"
                )
                await writer.drain()
        finally:
            self._clients.discard(client)

    async def _snapshot(self, writer: asyncio.StreamWriter) -> None:
        frame = self.latest
        if frame is None:  # nothing rendered yet: wait for the next frame
            client = _Client()
            self._clients.add(client)
            try:
                async with asyncio.timeout(REQUEST_TIMEOUT_S):
                    await client.ready.wait()
            except TimeoutError:
                await self._reply(writer, "503 Service Unavailable", b"no frame yet\n")
                return
            finally:
                self._clients.discard(client)
            frame = client.latest
        assert frame is not None
        writer.write(
            b"HTTP/1.1 200 OK\r\n"
            + frame.part_headers()
            + b"Connection: close\r\n\r\n"
            + frame.jpeg
        )
        await writer.drain()
