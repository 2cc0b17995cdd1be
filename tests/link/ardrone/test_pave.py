"""PaVE framing: the spec's V6 headers, the npm ar-drone PaVEParser as a peer, a stream cut at
every chunk boundary, garbage between frames, and the encoder."""

from __future__ import annotations

import hashlib
import random

import pytest

from groundstation.errors import InputError
from groundstation.link.ardrone.pave import (
    PAVE_HEADER_BYTES,
    PAVE_SIGNATURE,
    FrameType,
    PaveFrame,
    PaveHeader,
    PaveSplitter,
    encode_pave,
    parse_pave_header,
    pave_for_h264,
)
from tests.link.ardrone.node_peer import fixture_bytes, fixture_path, run_node


def split(stream: bytes, chunk_bytes: int) -> tuple[list[PaveFrame], PaveSplitter]:
    splitter = PaveSplitter()
    frames = [
        frame
        for at in range(0, len(stream), chunk_bytes)
        for frame in splitter.feed(stream[at : at + chunk_bytes])
    ]
    return frames, splitter


def test_v6_first_headers() -> None:
    first = parse_pave_header(fixture_bytes("pave.bin"))
    assert first == PaveHeader(
        payload_size=2632, frame_number=17368, timestamp_ms=1792570814, encoded_width=640,
        encoded_height=368, display_width=640, display_height=360, frame_type=FrameType.P,
        header_size=64, version=2, codec=4, total_chunks=1, chunk_index=0, control=0,
        stream_byte_position=72366960, stream_id=5, total_slices=1, slice_index=0,
        header1_size=0, header2_size=0, advertised_size=2632,
    )
    frames, splitter = split(fixture_bytes("pave-68.bin"), 1 << 20)
    assert len(frames) == 5 and splitter.counters.dropped_bytes == 0
    idr = frames[0]
    assert (idr.header.header_size, idr.header.payload_size, idr.header.frame_number) == (
        68, 10180, 245401)
    assert (idr.header.frame_type, idr.header.header1_size, idr.header.header2_size) == (
        FrameType.IDR, 14, 10)
    assert (idr.header.stream_byte_position, idr.header.stream_id) == (1009151980, 1)
    assert idr.payload.startswith(bytes.fromhex("00000001" "6742801e"))


NODE_FIELDS = {
    "version": "version", "video_codec": "codec", "header_size": "header_size",
    "payload_size": "payload_size", "encoded_stream_width": "encoded_width",
    "encoded_stream_height": "encoded_height", "display_width": "display_width",
    "display_height": "display_height", "frame_number": "frame_number",
    "timestamp": "timestamp_ms", "total_chunks": "total_chunks", "chunk_index": "chunk_index",
    "frame_type": "frame_type", "control": "control", "stream_id": "stream_id",
    "total_slices": "total_slices", "slice_index": "slice_index",
    "header1_size": "header1_size", "header2_size": "header2_size",
    "advertised_size": "advertised_size",
}


@pytest.mark.parametrize(("name", "frames"), [("pave.bin", 20), ("pave-68.bin", 5)])
def test_node_fixtures_split_to_the_frames_node_reports(name: str, frames: int) -> None:
    theirs = run_node("pave.js", str(fixture_path(name)), "1460")  # one TCP segment a write
    ours, splitter = split(fixture_bytes(name), 1460)
    assert len(ours) == len(theirs) == frames
    for frame, node in zip(ours, theirs, strict=True):
        for node_name, our_name in NODE_FIELDS.items():
            assert getattr(frame.header, our_name) == node[node_name], node_name
        assert frame.header.stream_byte_position == (
            node["stream_byte_position_uw"] << 32 | node["stream_byte_position_lw"])
        assert hashlib.sha256(frame.payload).hexdigest() == node["payload_sha256"]
    assert splitter.counters.frames == frames and splitter.buffered_bytes == 0


@pytest.mark.realtime  # seconds of CPU: every boundary of a long stream
def test_every_chunk_boundary() -> None:
    stream = fixture_bytes("pave-68.bin")
    reference, _ = split(stream, len(stream))
    for cut in range(len(stream) + 1):
        splitter = PaveSplitter()
        frames = splitter.feed(stream[:cut]) + splitter.feed(stream[cut:])
        assert frames == reference, f"cut at {cut}"
    one_byte_at_a_time, splitter = split(fixture_bytes("pave.bin"), 1)
    assert len(one_byte_at_a_time) == 20 and splitter.counters.dropped_bytes == 0


def test_garbage_between_frames_is_skipped_and_counted() -> None:
    rng = random.Random(3)
    clean = fixture_bytes("pave.bin")
    reference, _ = split(clean, len(clean))
    pieces, garbage_bytes = [], 0
    for frame in reference:
        garbage = rng.choice([
            rng.randbytes(rng.randint(1, 500)),
            b"PaV",  # a partial signature
            PAVE_SIGNATURE + bytes(60),  # a false signature: header_size 0
            PAVE_SIGNATURE + b"\x02\x04\xff\xff" + bytes(56),  # header_size too large
            b"",
        ])
        garbage_bytes += len(garbage)
        pieces.append(garbage + encode_pave(frame.header, frame.payload))
    stream = b"".join(pieces) + b"trailing garbage"
    frames, splitter = split(stream, 997)
    assert frames == reference
    counters = splitter.counters
    assert counters.bad_headers >= 1
    assert counters.dropped_bytes + splitter.buffered_bytes == garbage_bytes + 16
    assert counters.frame_bytes + counters.dropped_bytes + splitter.buffered_bytes == len(stream)


def test_header_round_trip_and_encoder_checks() -> None:
    header = PaveHeader(payload_size=3, frame_number=2**32 - 1, timestamp_ms=123,
                        encoded_width=320, encoded_height=240, display_width=320,
                        display_height=240, header_size=68, stream_byte_position=2**40 + 7)
    wire = encode_pave(header, b"abc")
    assert len(wire) == 68 + 3
    assert parse_pave_header(wire) == header
    assert split(wire, 5)[0] == [PaveFrame(header, b"abc")]
    with pytest.raises(InputError, match="payload"):
        encode_pave(header, b"ab")
    with pytest.raises(InputError, match="out of range"):
        encode_pave(PaveHeader(1, 2**33, 0, 1, 1, 1, 1), b"x")
    assert parse_pave_header(wire[:PAVE_HEADER_BYTES - 1]) is None


def test_an_advertisement_header_carries_no_payload() -> None:
    advert = PaveHeader(payload_size=5000, frame_number=1, timestamp_ms=0, encoded_width=640,
                        encoded_height=368, display_width=640, display_height=360, control=1)
    after = PaveHeader(payload_size=2, frame_number=2, timestamp_ms=0, encoded_width=640,
                       encoded_height=368, display_width=640, display_height=360)
    frames, _ = split(encode_pave(advert, b"") + encode_pave(after, b"ok"), 7)
    assert [f.payload for f in frames] == [b"", b"ok"]


def test_pave_for_h264_reads_the_nal_units() -> None:
    sps = bytes.fromhex("00000001" "6742801e8b680a02f795")  # as in pave-68.bin
    pps = bytes.fromhex("00000001" "68ce01a87720")
    idr = sps + pps + b"\x00\x00\x01\x65" + b"\x88" * 30
    header = parse_pave_header(pave_for_h264(idr, frame_number=4, timestamp_ms=132,
                                             width=320, height=180))
    assert header is not None
    assert (header.frame_type, header.header1_size, header.header2_size) == (FrameType.IDR, 14, 10)
    assert (header.encoded_width, header.encoded_height) == (320, 192)  # macroblocks
    p_frame = parse_pave_header(pave_for_h264(b"\x00\x00\x00\x01\x41\x9a" + bytes(20),
                                              frame_number=5, timestamp_ms=165,
                                              width=320, height=240))
    assert p_frame is not None and p_frame.frame_type == FrameType.P
    assert p_frame.header1_size == p_frame.header2_size == 0
