"""The bottom camera as an AR.Drone 2.0 streams it: H.264 in PaVE frames on a TCP port.

While a client is connected and the bottom camera is the selected channel, the SimDrone's
camera is rendered at its frame rate (`[sim.camera] frame_rate_hz`) on the emulator's
timeline (`next_due_s` / `pump`), encoded by the groundstation's `H264Encoder` (an IDR a
second, and one for every new client) and written as `pave_for_h264` frames: frame numbers
consecutive, timestamps the capture time in milliseconds on the emulator's clock. A client
whose socket is backed up by more than `max_backlog_bytes` skips frames until the next IDR,
so a slow client never holds the others or the emulator up. What clients send is ignored.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

from groundstation.link.ardrone.pave import FrameType, pave_for_h264
from groundstation.link.h264 import H264Encoder, H264EncoderParams
from sim_bridge.drone import SimDrone
from sim_bridge.runner import TIME_EPS_S

_FRAME_TYPE_OFFSET = 30  # in the PaVE header


@dataclass(slots=True)
class VideoCounters:
    video_clients: int = 0  # connections accepted
    video_frames_encoded: int = 0
    video_frames_sent: int = 0  # frame x client
    video_frames_skipped: int = 0  # frame x client: backed up, or waiting for an IDR
    video_bytes_sent: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass(slots=True)
class _VideoClient:
    transport: asyncio.WriteTransport
    waiting_for_idr: bool = True
    keyframe_requested: bool = False


class _VideoConnection(asyncio.Protocol):
    """One TCP client of the video port; what it sends is ignored, as the drone does."""

    def __init__(self, video: ArdroneVideo) -> None:
        self._video = video
        self._client: _VideoClient | None = None

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.WriteTransport)
        self._client = _VideoClient(transport)
        self._video.add_client(self._client)

    def connection_lost(self, exc: Exception | None) -> None:
        if self._client is not None:
            self._video.remove_client(self._client)


class ArdroneVideo:
    """The bottom camera as PaVE-framed H.264 to every TCP client; a `Scheduled` adapter."""

    def __init__(self, sim: SimDrone, streaming: Callable[[], bool],
                 max_backlog_bytes: int) -> None:
        """`streaming()` says whether the bottom camera is the selected channel now."""
        self._sim = sim
        self._streaming = streaming
        self._camera = sim.camera
        self._max_backlog = max_backlog_bytes
        self._clients: list[_VideoClient] = []
        self.counters = VideoCounters()
        self._encoder: H264Encoder | None = None
        self._period_s = math.inf
        self._next_k = 0
        if self._camera is not None:
            model, rate_hz = self._camera.model, self._camera.params.frame_rate_hz
            self._encoder = H264Encoder(H264EncoderParams(
                width_px=model.width_px, height_px=model.height_px, fps=max(1, round(rate_hz)),
                keyframe_interval_frames=max(1, round(rate_hz))))
            self._period_s = 1.0 / rate_hz
            self._next_k = math.ceil(sim.time_s / self._period_s - 1e-9)
        self._frame_number = 0
        self._stream_bytes = 0

    def next_due_s(self) -> float:
        return self._next_k * self._period_s

    def pump(self, t_s: float) -> None:
        if self.next_due_s() > t_s + TIME_EPS_S:
            return
        self._next_k = max(self._next_k + 1, math.floor(t_s / self._period_s + 1e-9) + 1)
        if self._clients and self._streaming():
            self._send_frame()

    def _send_frame(self) -> None:
        assert self._encoder is not None  # pumped only with a camera (finite period)
        frame = self._sim.capture_frame()
        if frame is None:  # dropped by the camera model
            return
        unit = self._encoder.encode(frame.image)
        camera = self._encoder.params
        data = pave_for_h264(
            unit, frame_number=self._frame_number, timestamp_ms=round(frame.t_s * 1000),
            width=camera.width_px, height=camera.height_px,
            stream_byte_position=self._stream_bytes)
        self._frame_number = (self._frame_number + 1) & 0xFFFFFFFF
        self._stream_bytes += len(unit)
        self.counters.video_frames_encoded += 1
        is_idr = data[_FRAME_TYPE_OFFSET] == FrameType.IDR
        for client in self._clients:
            self._offer(client, data, is_idr)

    def _offer(self, client: _VideoClient, data: bytes, is_idr: bool) -> None:
        transport = client.transport
        backed_up = transport.get_write_buffer_size() > self._max_backlog
        if backed_up:
            client.waiting_for_idr = True
            client.keyframe_requested = False
        if client.waiting_for_idr and not is_idr:
            if not backed_up and not client.keyframe_requested:
                assert self._encoder is not None
                self._encoder.request_keyframe()
                client.keyframe_requested = True
            self.counters.video_frames_skipped += 1
            return
        client.waiting_for_idr = False
        transport.write(data)
        self.counters.video_frames_sent += 1
        self.counters.video_bytes_sent += len(data)

    def protocol(self) -> _VideoConnection:
        """A protocol for one new TCP client (the server's factory)."""
        return _VideoConnection(self)

    def add_client(self, client: _VideoClient) -> None:
        self._clients.append(client)
        self.counters.video_clients += 1

    def remove_client(self, client: _VideoClient) -> None:
        self._clients.remove(client)

    def close(self) -> None:
        for client in list(self._clients):
            client.transport.close()
