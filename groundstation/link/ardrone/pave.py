"""PaVE, the Parrot Video Encapsulation around each H.264 frame of the AR.Drone 2.0's TCP 5555.

Header (spec `ardrone-protocol.md` §3.2, little-endian; ARDroneLib video_encapsulation.h):

| off | type   | field                  | off | type   | field                        |
| --- | ------ | ---------------------- | --- | ------ | ---------------------------- |
| 0   | char 4 | "PaVE"                 | 28  | uint8  | total_chunks, chunk_index    |
| 4   | uint8  | version (2)            | 30  | uint8  | frame_type (1 IDR, 2 I, 3 P) |
| 5   | uint8  | codec (4 = H.264)      | 31  | uint8  | control (bit 0 advertisement)|
| 6   | uint16 | header_size (64 or 68) | 32  | uint32 | stream byte position lo, hi  |
| 8   | uint32 | payload_size           | 40  | uint16 | stream_id                    |
| 12  | uint16 | encoded width, height  | 42  | uint8  | total_slices, slice_index    |
| 16  | uint16 | display width, height  | 44  | uint8  | header1 (SPS), header2 (PPS) |
| 20  | uint32 | frame_number           | 48  | uint32 | advertised_size              |
| 24  | uint32 | timestamp, ms          | 52  |        | reserved to header_size      |

`PaveSplitter` turns arbitrary TCP chunks into whole frames: it always skips by
header_size, resynchronises on garbage by searching for the next "PaVE", and counts what it
drops. `encode_pave` / `pave_for_h264` write frames for the emulator.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field

from groundstation.errors import InputError

PAVE_SIGNATURE = b"PaVE"
PAVE_VERSION = 2
PAVE_MAX_HEADER_BYTES = 256  # 64 or 68 in practice; more means a false signature
PAVE_MAX_PAYLOAD_BYTES = 1 << 21  # a 720p IDR is about 100 kB
CODEC_H264 = 4
CONTROL_ADVERTISEMENT = 1 << 0  # a header with no payload behind it

_HEADER = struct.Struct("<4sBBHIHHHHIIBBBBIIHBBBB2sI12s")
PAVE_HEADER_BYTES = _HEADER.size  # 64


class FrameType(enum.IntEnum):
    UNKNOWN = 0
    IDR = 1  # SPS + PPS + IDR slice
    I = 2  # noqa: E741 (the H.264 name)
    P = 3
    HEADERS = 4


@dataclass(frozen=True, slots=True)
class PaveHeader:
    """One PaVE header, every field of the 64-byte layout."""

    payload_size: int
    frame_number: int
    timestamp_ms: int
    encoded_width: int
    encoded_height: int
    display_width: int
    display_height: int
    frame_type: int = FrameType.P
    header_size: int = PAVE_HEADER_BYTES
    version: int = PAVE_VERSION
    codec: int = CODEC_H264
    total_chunks: int = 1
    chunk_index: int = 0
    control: int = 0
    stream_byte_position: int = 0  # 64 bits, sent as a low and a high word
    stream_id: int = 0
    total_slices: int = 1
    slice_index: int = 0
    header1_size: int = 0
    header2_size: int = 0
    advertised_size: int = 0


@dataclass(frozen=True, slots=True)
class PaveFrame:
    header: PaveHeader
    payload: bytes


def parse_pave_header(data: bytes | bytearray) -> PaveHeader | None:
    """The header at the start of `data` (at least 64 bytes), or None when it is not one:
    wrong signature, header_size outside [64, 256], or payload_size over 2 MiB."""
    if len(data) < PAVE_HEADER_BYTES:
        return None
    (signature, version, codec, header_size, payload_size, encoded_width, encoded_height,
     display_width, display_height, frame_number, timestamp_ms, total_chunks, chunk_index,
     frame_type, control, position_low, position_high, stream_id, total_slices, slice_index,
     header1_size, header2_size, _, advertised_size, _) = _HEADER.unpack_from(data)
    if (
        signature != PAVE_SIGNATURE
        or not PAVE_HEADER_BYTES <= header_size <= PAVE_MAX_HEADER_BYTES
        or payload_size > PAVE_MAX_PAYLOAD_BYTES
    ):
        return None
    return PaveHeader(
        payload_size=payload_size,
        frame_number=frame_number,
        timestamp_ms=timestamp_ms,
        encoded_width=encoded_width,
        encoded_height=encoded_height,
        display_width=display_width,
        display_height=display_height,
        frame_type=frame_type,
        header_size=header_size,
        version=version,
        codec=codec,
        total_chunks=total_chunks,
        chunk_index=chunk_index,
        control=control,
        stream_byte_position=(position_high << 32) | position_low,
        stream_id=stream_id,
        total_slices=total_slices,
        slice_index=slice_index,
        header1_size=header1_size,
        header2_size=header2_size,
        advertised_size=advertised_size,
    )


def _body_bytes(header: PaveHeader) -> int:
    return 0 if header.control & CONTROL_ADVERTISEMENT else header.payload_size


def encode_pave(header: PaveHeader, payload: bytes) -> bytes:
    """Header (padded to `header.header_size`) + payload. Raises `InputError` when the
    payload length disagrees with `payload_size` or a field does not fit its width."""
    if len(payload) != _body_bytes(header):
        raise InputError(f"PaVE payload of {len(payload)} bytes, header says {header.payload_size}")
    if not PAVE_HEADER_BYTES <= header.header_size <= PAVE_MAX_HEADER_BYTES:
        raise InputError(f"PaVE header_size {header.header_size} is outside [64, 256]")
    try:
        packed = _HEADER.pack(
            PAVE_SIGNATURE, header.version, header.codec, header.header_size,
            header.payload_size, header.encoded_width, header.encoded_height,
            header.display_width, header.display_height, header.frame_number,
            header.timestamp_ms, header.total_chunks, header.chunk_index, header.frame_type,
            header.control, header.stream_byte_position & 0xFFFFFFFF,
            header.stream_byte_position >> 32, header.stream_id, header.total_slices,
            header.slice_index, header.header1_size, header.header2_size, b"",
            header.advertised_size, b"",
        )
    except struct.error as exc:
        raise InputError(f"PaVE header field out of range: {exc}") from None
    return packed + bytes(header.header_size - PAVE_HEADER_BYTES) + payload


def _nal_units(payload: bytes) -> list[tuple[int, int]]:
    """(start, nal type) of each Annex-B NAL unit; start is where its start code begins."""
    units: list[tuple[int, int]] = []
    at = payload.find(b"\x00\x00\x01")
    while at >= 0 and at + 3 < len(payload):
        start = at - 1 if at > 0 and payload[at - 1] == 0 else at
        units.append((start, payload[at + 3] & 0x1F))
        at = payload.find(b"\x00\x00\x01", at + 3)
    return units


_NAL_IDR_SLICE, _NAL_SPS, _NAL_PPS = 5, 7, 8


def pave_for_h264(
    payload: bytes,
    *,
    frame_number: int,
    timestamp_ms: int,
    width: int,
    height: int,
    stream_byte_position: int = 0,
    stream_id: int = 0,
) -> bytes:
    """One access unit of Annex-B H.264 in a 64-byte PaVE header, as the drone frames it:
    frame type IDR when it holds an IDR slice (P otherwise), header1 / header2 = the sizes of
    its SPS / PPS NAL units with their start codes, encoded size rounded up to macroblocks."""
    units = _nal_units(payload)
    ends = [start for start, _ in units[1:]] + [len(payload)]
    sizes = {nal: end - start for (start, nal), end in zip(units, ends, strict=True)}
    is_idr = _NAL_IDR_SLICE in sizes
    header = PaveHeader(
        payload_size=len(payload),
        frame_number=frame_number,
        timestamp_ms=timestamp_ms,
        encoded_width=-(-width // 16) * 16,
        encoded_height=-(-height // 16) * 16,
        display_width=width,
        display_height=height,
        frame_type=FrameType.IDR if is_idr else FrameType.P,
        stream_byte_position=stream_byte_position,
        stream_id=stream_id,
        header1_size=min(sizes.get(_NAL_SPS, 0), 255),
        header2_size=min(sizes.get(_NAL_PPS, 0), 255),
        advertised_size=len(payload),
    )
    return encode_pave(header, payload)


@dataclass(slots=True)
class PaveCounters:
    """`frames` emitted; `dropped_bytes` skipped while searching for a signature (garbage,
    and the first byte of each false signature); `bad_headers` "PaVE" matches whose header
    made no sense. Bytes in = bytes in emitted frames + dropped_bytes + `buffered_bytes`."""

    frames: int = 0
    frame_bytes: int = 0
    dropped_bytes: int = 0
    bad_headers: int = 0


@dataclass(slots=True)
class PaveSplitter:
    """Splits a PaVE byte stream, fed in chunks of any size, into whole frames."""

    counters: PaveCounters = field(default_factory=PaveCounters)
    _buffer: bytearray = field(default_factory=bytearray, init=False, repr=False)
    _header: PaveHeader | None = field(default=None, init=False, repr=False)

    @property
    def buffered_bytes(self) -> int:
        return len(self._buffer)

    def reset(self) -> None:
        """Forget a partial frame (after a reconnect)."""
        self.counters.dropped_bytes += len(self._buffer)
        self._buffer.clear()
        self._header = None

    def feed(self, chunk: bytes) -> list[PaveFrame]:
        """The frames completed by `chunk`, in stream order."""
        self._buffer += chunk
        frames: list[PaveFrame] = []
        while (frame := self._next_frame()) is not None:
            frames.append(frame)
        return frames

    def _next_frame(self) -> PaveFrame | None:
        buffer = self._buffer
        while self._header is None:
            if not self._skip_to_signature() or len(buffer) < PAVE_HEADER_BYTES:
                return None
            self._header = parse_pave_header(buffer)
            if self._header is None:  # a "PaVE" inside garbage or a payload
                self.counters.bad_headers += 1
                self._drop(1)
        total = self._header.header_size + _body_bytes(self._header)
        if len(buffer) < total:
            return None
        frame = PaveFrame(self._header, bytes(buffer[self._header.header_size : total]))
        del buffer[:total]
        self._header = None
        self.counters.frames += 1
        self.counters.frame_bytes += total
        return frame

    def _skip_to_signature(self) -> bool:
        """Drop bytes up to the next "PaVE"; False when there is none yet (a partial
        signature at the end is kept)."""
        buffer = self._buffer
        at = buffer.find(PAVE_SIGNATURE)
        if at < 0:
            keep = next(
                (n for n in (3, 2, 1) if buffer.endswith(PAVE_SIGNATURE[:n])), 0
            )
            self._drop(len(buffer) - keep)
            return False
        self._drop(at)
        return True

    def _drop(self, count: int) -> None:
        if count:
            del self._buffer[:count]
            self.counters.dropped_bytes += count
