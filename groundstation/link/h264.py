"""H.264 through PyAV: a decoder for PaVE payloads (grey images) and an encoder for the emulator.

Decoding follows the SDK's rule (spec `ardrone-protocol.md` §3.2): start at the first IDR
frame, and after a gap in `frame_number` wait for the next IDR or I frame, since P frames
that refer to a lost frame decode to garbage. One persistent decoder context carries the
reference frames from one payload to the next. A broken payload is counted, never raised.

The encoder is libx264 as bundled with PyAV's wheels, tuned so that every image comes out
as one access unit at once (zerolatency, no B-frames), with SPS and PPS repeated in-band
at every IDR so that a client that joins late can start decoding.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import av
import av.error
import numpy as np
from numpy.typing import NDArray

from groundstation.config import require
from groundstation.errors import InputError
from groundstation.link.ardrone.pave import FrameType, PaveFrame


@dataclass(slots=True)
class H264DecoderCounters:
    """Every payload given to `H264Decoder.decode` ends in exactly one of `decoded`,
    `decode_failures` (FFmpeg refused it) or `skipped` (before a keyframe, or empty)."""

    decoded: int = 0
    decode_failures: int = 0
    skipped: int = 0
    images: int = 0  # images produced by the decoded payloads


class H264Decoder:
    """Turns the PaVE frames of one video stream into grey uint8 images (H x W)."""

    def __init__(self) -> None:
        self.counters = H264DecoderCounters()
        self._context = self._new_context()
        self._last_frame_number: int | None = None
        self._waiting_for_keyframe = True
        self._seen_idr = False

    @staticmethod
    def _new_context() -> av.VideoCodecContext:
        context = av.CodecContext.create("h264", "r")
        context.thread_count = 1  # frame threading would hold frames back
        return context

    def reset(self) -> None:
        """Start again as for a new stream (after a reconnect): fresh context, wait for IDR."""
        self._context = self._new_context()
        self._last_frame_number = None
        self._waiting_for_keyframe = True
        self._seen_idr = False

    def decode(self, frame: PaveFrame) -> list[NDArray[np.uint8]]:
        """The images this frame completes (normally one), cropped to the display size."""
        header = frame.header
        last = self._last_frame_number
        self._last_frame_number = header.frame_number
        if last is not None and header.frame_number != (last + 1) & 0xFFFFFFFF:
            self._waiting_for_keyframe = True
        if self._waiting_for_keyframe:
            restart = header.frame_type == FrameType.IDR or (
                header.frame_type == FrameType.I and self._seen_idr
            )
            if not restart:
                self.counters.skipped += 1
                return []
        if not frame.payload:
            self.counters.skipped += 1
            return []
        try:
            decoded = self._context.decode(av.Packet(frame.payload))
            images = [self._grey(image, header.display_width, header.display_height)
                      for image in decoded]
        except av.error.FFmpegError:
            self.counters.decode_failures += 1
            self._waiting_for_keyframe = True
            return []
        self.counters.decoded += 1
        self.counters.images += len(images)
        self._waiting_for_keyframe = False
        self._seen_idr = self._seen_idr or header.frame_type == FrameType.IDR
        return images

    @staticmethod
    def _grey(image: av.VideoFrame, width: int, height: int) -> NDArray[np.uint8]:
        grey = np.asarray(image.to_ndarray(format="gray"), dtype=np.uint8)
        if 0 < height <= grey.shape[0] and 0 < width <= grey.shape[1]:
            grey = grey[:height, :width]
        return np.ascontiguousarray(grey)


@dataclass(frozen=True, slots=True)
class H264EncoderParams:
    """The emulator's bottom camera stream (a QVGA sensor on the AR.Drone 2.0)."""

    width_px: int = 320
    height_px: int = 240
    fps: int = 30
    keyframe_interval_frames: int = 30  # one IDR a second: a late client waits at most 1 s
    crf: int = 23  # x264 constant quality; lower is better
    preset: str = "ultrafast"

    def __post_init__(self) -> None:
        require(self.width_px > 0 and self.width_px % 2 == 0, "width_px", "must be even, > 0")
        require(self.height_px > 0 and self.height_px % 2 == 0, "height_px", "must be even, > 0")
        require(self.fps > 0, "fps", "must be positive")
        require(self.keyframe_interval_frames >= 1, "keyframe_interval_frames", "must be >= 1")
        require(0 <= self.crf <= 51, "crf", "must be in [0, 51]")


class H264Encoder:
    """Encodes images (grey H x W, or BGR H x W x 3, uint8) into Annex-B access units."""

    def __init__(self, params: H264EncoderParams | None = None) -> None:
        self.params = params or H264EncoderParams()
        context = av.CodecContext.create("libx264", "w")
        context.width = self.params.width_px
        context.height = self.params.height_px
        context.pix_fmt = "yuv420p"
        context.framerate = Fraction(self.params.fps, 1)
        context.time_base = Fraction(1, self.params.fps)
        context.gop_size = self.params.keyframe_interval_frames
        context.max_b_frames = 0
        context.thread_count = 1
        context.options = {
            "preset": self.params.preset,
            "tune": "zerolatency",
            "crf": str(self.params.crf),
            "forced-idr": "1",  # request_keyframe() gives an IDR, not a plain I frame
        }
        self._context = context
        self._pts = 0
        self._force_keyframe = False

    def request_keyframe(self) -> None:
        """Make the next image an IDR (a client has just connected)."""
        self._force_keyframe = True

    def encode(self, image: NDArray[np.uint8]) -> bytes:
        """One access unit for `image`: SPS + PPS + IDR slice, or a P slice."""
        shape = (self.params.height_px, self.params.width_px)
        if image.dtype != np.uint8 or image.shape[:2] != shape or image.ndim not in (2, 3) or (
            image.ndim == 3 and image.shape[2] != 3
        ):
            raise InputError(
                f"H.264 encoder expects a uint8 {shape[1]}x{shape[0]} (width x height) grey or "
                f"BGR image, got {image.dtype} of shape {image.shape}"
            )
        source = av.VideoFrame.from_ndarray(
            np.ascontiguousarray(image), format="gray" if image.ndim == 2 else "bgr24"
        )
        frame = source.reformat(format="yuv420p")
        frame.pts = self._pts
        self._pts += 1
        if self._force_keyframe:
            frame.pict_type = av.video.frame.PictureType.I
            self._force_keyframe = False
        return b"".join(bytes(packet) for packet in self._context.encode(frame))
