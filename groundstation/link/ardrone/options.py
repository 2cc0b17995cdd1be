"""Navdata options beyond the demo one: the firmware's time option, the emulator's range sweep.

`ardrone_navdata` decodes the header, the demo option and the checksum, and walks every other
option by its size. This module reads and writes the two more options the link uses (pure;
no clock, no socket):

- **time, tag 1** (firmware; asked for with bit 1 of `general:navdata_options`): the drone's
  clock when the packet left, a uint32 of 11 bits of seconds over 21 bits of microseconds
  (npm ar-drone's `droneTimeToMilliSeconds`), so it wraps every 2,048 s. The PaVE timestamps
  of the video are on the same boot clock, in milliseconds; the link maps both modulo
  2,048 s onto its own clock (`drone_clock_s`).
- **range sweep, tag 0xFE00** (an *emulator extension*, not firmware): the front range
  sensor of `python -m sim_bridge --protocol ardrone`. A real AR.Drone 2.0 has no range
  sensor and never sends it; the tag lies outside the firmware's tags (0 to 27) and apart
  from the checksum's 0xFFFF, and every parser that walks options by size (ours, npm
  ar-drone's) skips it. Layout, little-endian, after the usual tag and size:

  | off | type      | field                                                              |
  | --- | --------- | ------------------------------------------------------------------ |
  | 4   | float32   | min_range_m                                                        |
  | 8   | float32   | max_range_m                                                        |
  | 12  | float32   | sector_width_rad                                                   |
  | 16  | uint16    | n, the sectors that follow; then 2 bytes of padding                |
  | 20  | 8 bytes n | per sector: float32 bearing_rad (counter-clockwise from forward) and  |
  |     |           | float32 distance_m (-1: nothing seen out to max_range_m)            |

`with_options` puts encoded options in front of a packet's checksum option and recomputes
the checksum, so `encode_navdata`'s packets carry them unchanged otherwise.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from groundstation.errors import InputError
from groundstation.types import RangeReading

TAG_TIME = 1
TIME_OPTIONS_MASK = 1 << TAG_TIME
"""The `general:navdata_options` bit that asks for the time option."""
DRONE_CLOCK_WRAP_S = 2048.0  # 11 bits of seconds
TAG_RANGE_SWEEP = 0xFE00
RANGE_SWEEP_MAX_SECTORS = 360
RANGE_SWEEP_MAX_M = 100.0
CLEAR = -1.0  # a sector that saw nothing out to max_range_m
BEARING_LIMIT_RAD = math.pi + 1e-6  # pi, rounded up to float32 on the wire

_OPTION_HEADER = struct.Struct("<HH")
_CHECKSUM = struct.Struct("<HHI")
_TIME = struct.Struct("<HHI")
_SWEEP_HEAD = struct.Struct("<HHfffH2x")
_SECTOR = struct.Struct("<ff")
_HEADER_BYTES = 16
_MICROSECONDS = 1 << 21


def drone_clock_s(t_s: float) -> float:
    """A time on the drone's boot clock, reduced to the 2,048 s the time option can hold."""
    return math.fmod(t_s, DRONE_CLOCK_WRAP_S)


def option_data(packet: bytes, tag: int) -> bytes | None:
    """The data (after tag and size) of the first option `tag` in `packet`, or None.

    For packets `parse_navdata` accepted (their option sizes were checked there); anything
    else gives None rather than an exception.
    """
    offset = _HEADER_BYTES
    while offset + _OPTION_HEADER.size <= len(packet):
        found, size = _OPTION_HEADER.unpack_from(packet, offset)
        if size < _OPTION_HEADER.size or offset + size > len(packet):
            return None
        if found == tag:
            return packet[offset + _OPTION_HEADER.size : offset + size]
        offset += size
    return None


def with_options(packet: bytes, *options: bytes) -> bytes:
    """`packet` (ending in its checksum option) with `options` inserted before the checksum."""
    if len(packet) < _HEADER_BYTES + _CHECKSUM.size:
        raise InputError(f"navdata packet of {len(packet)} bytes has no checksum option")
    body = packet[: -_CHECKSUM.size] + b"".join(options)
    return body + _CHECKSUM.pack(0xFFFF, _CHECKSUM.size, sum(body) & 0xFFFFFFFF)


# --- time (tag 1) ---------------------------------------------------------------------------


def encode_time_option(t_s: float) -> bytes:
    """The time option for `t_s` seconds on the drone's clock (taken modulo 2,048 s)."""
    if not math.isfinite(t_s) or t_s < 0:
        raise InputError(f"navdata time {t_s!r} must be a finite, non-negative number")
    wrapped = drone_clock_s(t_s)
    seconds = int(wrapped)
    microseconds = min(999_999, round((wrapped - seconds) * 1e6))
    return _TIME.pack(TAG_TIME, _TIME.size, (seconds << 21) | microseconds)


def decode_time_option(data: bytes) -> float | None:
    """Seconds (modulo 2,048) of a time option's data, or None when it is not one."""
    if len(data) != _TIME.size - _OPTION_HEADER.size:
        return None
    value: int = struct.unpack("<I", data)[0]
    microseconds = value % _MICROSECONDS
    if microseconds > 999_999:
        return None
    return float((value >> 21) + microseconds / 1e6)


# --- the emulator's range sweep (tag 0xFE00) --------------------------------------------------


def encode_range_option(
    bearings_rad: Sequence[float],
    distances_m: Sequence[float | None],
    *,
    sector_width_rad: float,
    min_range_m: float,
    max_range_m: float,
) -> bytes:
    """The range-sweep option: sector i at `bearings_rad[i]` saw `distances_m[i]` (None:
    nothing out to `max_range_m`). Raises `InputError` for anything a parser would refuse."""
    if len(bearings_rad) != len(distances_m) or len(bearings_rad) > RANGE_SWEEP_MAX_SECTORS:
        raise InputError(
            f"range sweep: {len(bearings_rad)} bearings and {len(distances_m)} distances "
            f"(at most {RANGE_SWEEP_MAX_SECTORS} of each, as many of one as of the other)"
        )
    if not _geometry_ok(sector_width_rad, min_range_m, max_range_m):
        raise InputError(
            f"range sweep geometry: sector {sector_width_rad!r} rad, range "
            f"{min_range_m!r}..{max_range_m!r} m"
        )
    sectors = b""
    for bearing, distance in zip(bearings_rad, distances_m, strict=True):
        value = CLEAR if distance is None else distance
        if not _sector_ok(bearing, value, min_range_m, max_range_m):
            raise InputError(f"range sweep sector {bearing!r} rad, {distance!r} m")
        sectors += _SECTOR.pack(bearing, value)
    head = _SWEEP_HEAD.pack(
        TAG_RANGE_SWEEP,
        _SWEEP_HEAD.size + len(sectors),
        min_range_m,
        max_range_m,
        sector_width_rad,
        len(bearings_rad),
    )
    return head + sectors


def decode_range_option(data: bytes, *, time_s: float) -> RangeReading | None:
    """The sweep in a range-sweep option's data, stamped `time_s`, or None when the data is
    malformed (sizes, non-finite numbers, a distance outside the sensor's range)."""
    fixed = _SWEEP_HEAD.size - _OPTION_HEADER.size
    if len(data) < fixed:
        return None
    min_m, max_m, width_rad, count = struct.unpack_from("<fffH", data)
    if len(data) != fixed + count * _SECTOR.size or not _geometry_ok(width_rad, min_m, max_m):
        return None
    hits: list[tuple[float, float]] = []
    clear: list[float] = []
    for i in range(count):
        bearing, distance = _SECTOR.unpack_from(data, fixed + i * _SECTOR.size)
        if not _sector_ok(bearing, distance, min_m, max_m):
            return None
        if distance == CLEAR:
            clear.append(bearing)
        else:
            hits.append((bearing, distance))
    return RangeReading(
        time_s=time_s,
        bearings_rad=tuple(b for b, _ in hits),
        distances_m=tuple(d for _, d in hits),
        clear_bearings_rad=tuple(clear),
        min_range_m=min_m,
        max_range_m=max_m,
        sector_width_rad=width_rad,
    )


def _geometry_ok(width_rad: float, min_m: float, max_m: float) -> bool:
    return (
        all(math.isfinite(v) for v in (width_rad, min_m, max_m))
        and 0.0 < width_rad <= math.tau
        and 0.0 <= min_m < max_m <= RANGE_SWEEP_MAX_M
    )


def _sector_ok(bearing_rad: float, distance_m: float, min_m: float, max_m: float) -> bool:
    if not (math.isfinite(bearing_rad) and abs(bearing_rad) <= BEARING_LIMIT_RAD):
        return False
    return distance_m == CLEAR or (math.isfinite(distance_m) and min_m <= distance_m <= max_m)
