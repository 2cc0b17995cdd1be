"""The MJPEG camera reader's settings (`[link.mavlink.mjpeg]`), apart from the reader: a
configuration or a lockstep flight reads them without importing aiohttp's HTTP client."""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.config import require


@dataclass(frozen=True, slots=True)
class MjpegParams:
    connect_timeout_s: float = 3.0
    read_timeout_s: float = 2.0  # no data for this long: the stream is dead, reconnect
    reconnect_delay_s: float = 0.5
    max_part_bytes: int = 4 * 1024 * 1024
    max_timestamp_age_s: float = 5.0  # an X-Timestamp older than this (clock skew) is refused

    def __post_init__(self) -> None:
        for key in ("connect_timeout_s", "read_timeout_s", "reconnect_delay_s",
                    "max_timestamp_age_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        require(self.max_part_bytes > 0, "max_part_bytes", "must be positive")
