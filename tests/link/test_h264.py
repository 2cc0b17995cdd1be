"""H.264 through PyAV: our encoder's stream, framed in PaVE, split and decoded back to the
source images; the npm package's recorded drone streams; broken frames counted, not raised."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from numpy.typing import NDArray

from groundstation.config import FieldError
from groundstation.errors import InputError
from groundstation.link.ardrone.pave import (
    FrameType,
    PaveFrame,
    PaveHeader,
    PaveSplitter,
    pave_for_h264,
)
from groundstation.link.h264 import H264Decoder, H264Encoder, H264EncoderParams
from tests.link.ardrone.node_peer import fixture_bytes

MIN_PSNR_DB = 35.0
WIDTH, HEIGHT = 320, 240


def scene(index: int) -> NDArray[np.uint8]:
    """A moving, textured grey image (smooth enough for x264 to code well at 320x240)."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float64)
    image = 128 + 50 * np.sin((x + 4 * index) / 11.0) * np.cos((y - 2 * index) / 17.0)
    image[40:90, 60 + 3 * index : 120 + 3 * index] = 230  # a bright block moving right
    return np.asarray(np.clip(image, 0, 255), dtype=np.uint8)


def psnr_db(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255.0**2 / mse)


def encoded_stream(count: int, encoder: H264Encoder | None = None) -> bytes:
    encoder = encoder or H264Encoder()
    return b"".join(
        pave_for_h264(encoder.encode(scene(i)), frame_number=i, timestamp_ms=33 * i,
                      width=WIDTH, height=HEIGHT)
        for i in range(count)
    )


def test_encoded_stream_round_trip_frame_by_frame() -> None:
    stream = encoded_stream(45)
    rng = random.Random(8)
    splitter, decoder = PaveSplitter(), H264Decoder()
    frames: list[PaveFrame] = []
    at = 0
    while at < len(stream):  # arbitrary TCP chunks
        size = rng.randint(1, 3000)
        frames += splitter.feed(stream[at : at + size])
        at += size
    assert [f.header.frame_number for f in frames] == list(range(45))
    assert frames[0].header.frame_type == FrameType.IDR and frames[0].header.header1_size > 0
    assert frames[30].header.frame_type == FrameType.IDR  # keyframe_interval_frames
    for frame in frames:
        images = decoder.decode(frame)
        assert len(images) == 1, "zerolatency, no B-frames: each frame decodes at once"
        (image,) = images
        assert image.shape == (HEIGHT, WIDTH) and image.dtype == np.uint8
        assert psnr_db(image, scene(frame.header.frame_number)) > MIN_PSNR_DB
    assert decoder.counters.decoded == decoder.counters.images == 45


def test_bgr_input_and_a_requested_keyframe() -> None:
    encoder = H264Encoder()
    grey = scene(0)
    first = encoder.encode(np.dstack([grey, grey, grey]))
    second = encoder.encode(grey)
    encoder.request_keyframe()
    forced = encoder.encode(grey)
    idr_slice = b"\x00\x00\x01\x65"
    assert idr_slice in first and idr_slice not in second and idr_slice in forced
    with pytest.raises(InputError, match="320x240"):
        encoder.encode(np.zeros((HEIGHT, WIDTH + 2), np.uint8))
    with pytest.raises(InputError, match="grey or BGR"):
        encoder.encode(np.zeros((HEIGHT, WIDTH, 4), np.uint8))
    with pytest.raises(FieldError, match="width_px"):
        H264EncoderParams(width_px=321)


def test_the_drones_recorded_streams_decode() -> None:
    for name, decoded, skipped in [("pave-68.bin", 5, 0), ("pave.bin", 17, 3)]:
        decoder = H264Decoder()
        images = [image for frame in PaveSplitter().feed(fixture_bytes(name))
                  for image in decoder.decode(frame)]
        assert len(images) == decoded, name
        assert all(image.shape == (360, 640) for image in images)  # cropped from 640x368
        assert (decoder.counters.skipped, decoder.counters.decode_failures) == (skipped, 0)


def _frame(payload: bytes, number: int, frame_type: int) -> PaveFrame:
    header = PaveHeader(len(payload), number, 0, WIDTH, HEIGHT, WIDTH, HEIGHT, frame_type)
    return PaveFrame(header, payload)


def test_broken_frames_are_counted_never_raised() -> None:
    rng = random.Random(21)
    splitter = PaveSplitter()
    good = splitter.feed(encoded_stream(40))
    decoder = H264Decoder()
    for frame in good[:5]:
        assert len(decoder.decode(frame)) == 1
    # Garbage where a frame should be: noise, truncations, empty, start codes with junk.
    broken = [
        rng.randbytes(3000),
        good[5].payload[: len(good[5].payload) // 3],
        b"",
        b"\x00\x00\x00\x01\x65" + rng.randbytes(500),
        b"\x00\x00\x00\x01\x67\xff\xff\xff",
    ]
    for number, payload in enumerate(broken, start=5):
        decoder.decode(_frame(payload, number, rng.choice([FrameType.IDR, FrameType.P])))
    counters = decoder.counters
    assert counters.decoded + counters.decode_failures + counters.skipped == 10
    assert counters.decode_failures + counters.skipped >= 1
    # After the damage, a gap: P frames wait for the next IDR (frame 30), then all decode.
    images = [len(decoder.decode(frame)) for frame in good[12:40]]
    assert images[: 30 - 12] == [0] * (30 - 12)
    assert images[30 - 12 :] == [1] * (40 - 30)
    decoder.reset()
    assert decoder.decode(good[31]) == []  # a fresh stream starts at an IDR
