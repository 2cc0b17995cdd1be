"""AR.Drone link settings, their `[ardrone]` TOML table and the `ardrone://HOST` URI.

`ardrone://HOST` uses the drone's own ports: AT commands on UDP `port_base + 6` (5556),
navdata on UDP `port_base + 4` (5554), video on TCP `port_base + 5` (5555); `port_base`
defaults to 5550, and `at_port`, `navdata_port`, `video_port` override one port each. Every
scalar `ArdroneParams` field (and every `ArdroneLimits` field, by its own name) may follow in
the query, and `config=FILE` layers the `[ardrone]` table of a TOML file first:
`ardrone://192.168.1.1`, `ardrone://127.0.0.1?port_base=20000&euler_angle_max_rad=0.15`.
An unknown key or a bad value is a `ConfigError` (`link.uri`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

from groundstation.config import build, read_toml, require
from groundstation.errors import InputError
from groundstation.link.ardrone.config import (
    AT_OFFSET,
    NAVDATA_OFFSET,
    PORT_BASE,
    VIDEO_CHANNEL_BOTTOM,
    VIDEO_CHANNEL_FRONT,
    VIDEO_OFFSET,
    ArdroneLimits,
)
from groundstation.link.uri import query_fields, query_pairs, typed_query

SCHEME = "ardrone"
CONFIG_TABLE = "ardrone"
CONFIG_KEY = "config"  # not a setting: a TOML file layered under the URI's keys


@dataclass(frozen=True, slots=True)
class ArdroneParams:
    """AR.Drone link settings. A port of 0 means `port_base` plus that port's offset."""

    port_base: int = PORT_BASE
    at_port: int = 0  # 0: port_base + 6 (5556)
    navdata_port: int = 0  # 0: port_base + 4 (5554)
    video_port: int = 0  # 0: port_base + 5 (5555)
    connect_timeout_s: float = 5.0  # navdata in demo mode, every CONFIG acknowledged
    link_loss_s: float = 2.0  # no navdata this long: `connected` is False (the drone's own 2 s)
    keepalive_rate_hz: float = 30.0  # REF + PCMD (the SDK's 30 ms)
    command_timeout_s: float = 0.5  # caller silent this long: the keep-alive sends hover
    wake_up_period_s: float = 0.2  # navdata silent this long: wake the stream again
    config_ack_timeout_s: float = 0.5  # one CONFIG try (npm ar-drone's 500 ms)
    config_attempts: int = 3
    ctrl_resend_s: float = 0.05  # CTRL 5 re-sent until the ACK bit clears
    ftrim_repeats: int = 3  # FTRIM has no answer: sent this many times, one keep-alive apart
    video_channel: int = VIDEO_CHANNEL_BOTTOM
    video_connect_timeout_s: float = 2.0
    video_read_timeout_s: float = 2.0  # no video bytes this long: reconnect
    video_reconnect_delay_s: float = 0.5
    max_timestamp_age_s: float = 5.0  # an older (or future) capture stamp is not trusted
    receive_buffer_bytes: int = 1 << 20
    limits: ArdroneLimits = field(default_factory=ArdroneLimits)

    def __post_init__(self) -> None:
        require(1 <= self.port_base <= 65535 - 9, "port_base", "must be in 1..65526")
        for key in ("at_port", "navdata_port", "video_port"):
            require(0 <= getattr(self, key) <= 65535, key,
                    "must be in 0..65535 (0: from port_base)")
        for key in ("connect_timeout_s", "link_loss_s", "keepalive_rate_hz", "command_timeout_s",
                    "wake_up_period_s", "config_ack_timeout_s", "ctrl_resend_s",
                    "video_connect_timeout_s", "video_read_timeout_s", "video_reconnect_delay_s",
                    "max_timestamp_age_s"):
            value = getattr(self, key)
            require(math.isfinite(value) and value > 0, key, "must be positive")
        require(self.keepalive_rate_hz >= 1.0, "keepalive_rate_hz",
                "must be at least 1 Hz (the drone declares the link lost after 2 s)")
        require(self.config_attempts >= 1, "config_attempts", "must be at least 1")
        require(self.ftrim_repeats >= 1, "ftrim_repeats", "must be at least 1")
        require(self.video_channel in (VIDEO_CHANNEL_FRONT, VIDEO_CHANNEL_BOTTOM), "video_channel",
                "must be 0 (front) or 1 (bottom); the 2.0 has no other")
        require(self.receive_buffer_bytes > 0, "receive_buffer_bytes", "must be positive")

    @property
    def at_udp_port(self) -> int:
        return self.at_port or self.port_base + AT_OFFSET

    @property
    def navdata_udp_port(self) -> int:
        return self.navdata_port or self.port_base + NAVDATA_OFFSET

    @property
    def video_tcp_port(self) -> int:
        return self.video_port or self.port_base + VIDEO_OFFSET


def load_ardrone_params(path: str | Path, base: ArdroneParams | None = None) -> ArdroneParams:
    """The `[ardrone]` table of TOML file `path` layered on `base` (the defaults)."""
    document = read_toml(path)
    return build(ArdroneParams, document.get(CONFIG_TABLE, {}), source=str(path),
                 where=CONFIG_TABLE, base=base or ArdroneParams())


def parse_uri(uri: str, base: ArdroneParams | None = None) -> tuple[str, ArdroneParams]:
    """The host and settings of an `ardrone://HOST?key=value&...` URI (see the module note)."""
    parts = urlsplit(uri)
    if parts.scheme != SCHEME:
        raise InputError(f"{uri!r}: not an {SCHEME}:// URI")
    if not parts.hostname:
        raise InputError(f"{uri!r}: give the drone's address, e.g. {SCHEME}://192.168.1.1 "
                         "(the address the AR.Drone has on its own Wi-Fi)")
    if ":" in parts.netloc.rsplit("]", 1)[-1]:
        raise InputError(f"{uri!r}: the AR.Drone uses three ports; set them with "
                         "?port_base=N (AT N+6, navdata N+4, video N+5) or at_port=, "
                         "navdata_port=, video_port=")
    pairs = query_pairs(parts.query)
    params = base or ArdroneParams()
    config_file = pairs.pop(CONFIG_KEY, None)
    if config_file is not None:
        params = load_ardrone_params(config_file, params)
    # The limits are set by their own names: the URI stays flat.
    own = query_fields(ArdroneParams, exclude=("limits",))
    limit_keys = query_fields(ArdroneLimits)
    typed = typed_query(uri, pairs, own | limit_keys, also_known=(CONFIG_KEY,))
    table = {k: v for k, v in typed.items() if k in own}
    limits = {k: v for k, v in typed.items() if k in limit_keys}
    if limits:
        table["limits"] = limits
    return parts.hostname, build(ArdroneParams, table, source=uri, where="link URI",
                                 base=params)
