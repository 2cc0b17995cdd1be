"""The bottom camera over HTTP as MJPEG, the way companion-computer camera servers serve it.

    GET /stream.mjpg   multipart/x-mixed-replace; boundary=frame, one JPEG per part with
                       Content-Type, Content-Length, X-Timestamp (capture time in seconds on
                       the vehicle clock, as MAVLink time_boot_ms / 1000) and X-Frame-Index
    GET /snapshot.jpg  the latest frame as one JPEG (same headers)

Frames are rendered at `frame_rate_hz` on the emulator's timeline (`next_due_s` / `pump`),
only while someone watches. Each client holds the latest frame only: a slow reader skips
frames (counted) and never makes the others or the emulator wait. HTTP is aiohttp's
(`aiohttp.web`): an HTTP/1.1 client gets the stream in chunked transfer encoding, an
HTTP/1.0 one as it is, up to the end of the connection. `close` ends every stream.
"""

from __future__ import annotations

import asyncio
import math
from dataclasses import dataclass

from aiohttp import web

from sim_bridge.camera import encode_jpeg
from sim_bridge.drone import SimDrone

BOUNDARY = "frame"
REQUEST_TIMEOUT_S = 5.0
SHUTDOWN_S = 1.0  # a stream still writing to a stuck reader is cut after this at `close`
STREAM_PATH = "/stream.mjpg"
SNAPSHOT_PATH = "/snapshot.jpg"
NO_CACHE = {"Cache-Control": "no-cache, no-store", "Pragma": "no-cache"}


@dataclass(frozen=True, slots=True)
class EncodedFrame:
    t_s: float
    index: int
    jpeg: bytes

    def headers(self) -> dict[str, str]:
        return {"Content-Type": "image/jpeg", "Content-Length": str(len(self.jpeg)),
                "X-Timestamp": f"{self.t_s:.6f}", "X-Frame-Index": str(self.index)}

    def part(self) -> bytes:
        """One part of the multipart stream: delimiter, headers, the JPEG."""
        head = "".join(f"{name}: {value}\r\n" for name, value in self.headers().items())
        return f"--{BOUNDARY}\r\n{head}\r\n".encode("ascii") + self.jpeg + b"\r\n"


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
        self._runner: web.AppRunner | None = None
        self._closing = False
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
        app = web.Application()
        app.router.add_route("*", "/{path:.*}", self._serve)
        runner = web.AppRunner(app, access_log=None, shutdown_timeout=SHUTDOWN_S)
        await runner.setup()
        try:
            await web.TCPSite(runner, host, port).start()
        except BaseException:
            await runner.cleanup()
            raise
        self._runner = runner

    @property
    def address(self) -> tuple[str, int]:
        assert self._runner is not None
        host, port = self._runner.addresses[0][:2]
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
        """End every stream (each at its next wake-up), then stop listening."""
        self._closing = True
        for client in self._clients:
            client.ready.set()
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def _serve(self, request: web.Request) -> web.StreamResponse:
        if request.method != "GET":
            self.bad_requests += 1
            return web.Response(status=400, text="bad request\n")
        if request.path == STREAM_PATH:
            return await self._stream(request)
        if request.path == SNAPSHOT_PATH:
            return await self._snapshot()
        return web.Response(status=404, text=f"try {STREAM_PATH}\n")

    async def _stream(self, request: web.Request) -> web.StreamResponse:
        response = web.StreamResponse(headers={
            "Content-Type": f"multipart/x-mixed-replace; boundary={BOUNDARY}", **NO_CACHE})
        response.force_close()
        await response.prepare(request)
        client = _Client()
        self._clients.add(client)
        try:
            while not self._closing:
                await client.ready.wait()
                client.ready.clear()
                frame = client.latest
                if self._closing or frame is None:
                    break
                await response.write(frame.part())
        except ConnectionError:
            pass  # the client went away
        finally:
            self._clients.discard(client)
        return response

    async def _snapshot(self) -> web.Response:
        frame = self.latest
        if frame is None:  # nothing rendered yet: wait for the next frame
            client = _Client()
            self._clients.add(client)
            try:
                async with asyncio.timeout(REQUEST_TIMEOUT_S):
                    await client.ready.wait()
            except TimeoutError:
                return web.Response(status=503, text="no frame yet\n")
            finally:
                self._clients.discard(client)
            frame = client.latest
            if frame is None:  # closing
                return web.Response(status=503, text="closing\n")
        headers = frame.headers()
        del headers["Content-Length"]  # aiohttp sets it from the body
        return web.Response(body=frame.jpeg, headers=headers)
