"""MAVLink link settings and the `mavlink+udp://HOST:PORT?key=value` URI that sets them.

`mavlink+udp://HOST:PORT` listens on HOST:PORT and answers whoever talks (the usual
ground-station side: vehicles and SITL send to 14550); `?mode=connect` sends to HOST:PORT
from an ephemeral port instead. Any scalar `MavlinkParams` field may follow in the query
(`?mode=connect&gcs_sysid=250&video_uri=http://...`); an unknown key or a bad value is a
`ConfigError` (`link.uri`). `?signing_key=PATH` signs the link (the
file's checks are `mavlink.signing.load_key`'s). See docs/link.md.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field
from typing import Literal
from urllib.parse import urlsplit

from pymavlink.dialects.v20 import common as mavlink

from groundstation.config import build, require
from groundstation.errors import InputError
from groundstation.link.mavlink.setpoints import VisionSigmas
from groundstation.link.mjpeg_params import MjpegParams
from groundstation.link.uri import query_fields, query_pairs, typed_query

SCHEME = "mavlink+udp"
DEFAULT_PORT = 14550
MODE_KEY = "mode"  # not a setting: where the socket goes


@dataclass(frozen=True, slots=True)
class MavlinkParams:
    """MAVLink link settings; defaults from ../shared/spec/mavlink-notes.md."""

    gcs_sysid: int = 255  # ArduPilot treats 255 as its GCS
    gcs_compid: int = mavlink.MAV_COMP_ID_MISSIONPLANNER
    heartbeat_period_s: float = 1.0
    link_loss_s: float = 3.5  # QGroundControl's figure
    connect_timeout_s: float = 10.0
    command_ack_timeout_s: float = 1.0  # one try
    command_attempts: int = 3
    command_in_progress_s: float = 5.0  # after MAV_RESULT_IN_PROGRESS
    telemetry_rate_hz: float = 30.0  # ATTITUDE, LOCAL_POSITION_NED, OPTICAL_FLOW
    status_rate_hz: float = 2.0  # SYS_STATUS, EXTENDED_SYS_STATE
    obstacle_rate_hz: float = 10.0  # OBSTACLE_DISTANCE
    takeoff_altitude_m: float = 1.0
    flying_altitude_m: float = 0.3  # "flying" without EXTENDED_SYS_STATE
    interface: Literal["auto", "setpoint", "manual"] = "auto"  # see mavlink.modes
    # MANUAL_CONTROL z follows the autopilot (mavlink.modes); a value here is only checked.
    z_mode: Literal["auto", "signed", "throttle"] = "auto"
    setpoint_frame: Literal["body", "local"] = "body"  # local: rotated by the vehicle's yaw
    setpoint_shaping: Literal["model", "gain"] = "model"  # see mavlink.setpoints
    version_timeout_s: float = 1.5  # wait for AUTOPILOT_VERSION at connect (not generic)
    mode_confirm_s: float = 3.0  # a mode change must show in a HEARTBEAT within this
    preflight_retry_s: float = 0.5  # a refused take-off mode / arming tried again after this
    setpoint_stream_hz: float = 10.0  # zero setpoints before and while entering OFFBOARD
    offboard_lead_s: float = 0.5  # of them before asking for OFFBOARD (PX4 wants > 2 Hz)
    vision: VisionSigmas = field(default_factory=VisionSigmas)
    # The EKF origin sent to an autopilot that needs one (ArduPilot): the room's place on
    # Earth matters to nothing here, the local frame is the room's.
    origin_latitude_deg: float = 0.0
    origin_longitude_deg: float = 0.0
    origin_altitude_m: float = 0.0
    video_uri: str = ""  # overrides the camera's VIDEO_STREAM_INFORMATION
    signing_key: str = ""  # a MAVLink 2 signing key file (mavlink.signing); "": unsigned
    video_request_period_s: float = 1.0
    video_request_attempts: int = 5
    receive_buffer_bytes: int = 1 << 20
    mjpeg: MjpegParams = field(default_factory=MjpegParams)

    def __post_init__(self) -> None:
        for key in ("gcs_sysid", "gcs_compid"):
            require(1 <= getattr(self, key) <= 255, key, "must be in 1..255")
        for key in ("heartbeat_period_s", "link_loss_s", "connect_timeout_s",
                    "command_ack_timeout_s", "command_in_progress_s", "telemetry_rate_hz",
                    "status_rate_hz", "obstacle_rate_hz", "takeoff_altitude_m",
                    "video_request_period_s", "version_timeout_s", "mode_confirm_s",
                    "preflight_retry_s", "setpoint_stream_hz", "offboard_lead_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        require(self.command_attempts >= 1, "command_attempts", "must be at least 1")
        require(self.video_request_attempts >= 0, "video_request_attempts",
                "must not be negative")
        require(self.flying_altitude_m >= 0, "flying_altitude_m", "must not be negative")
        require(abs(self.origin_latitude_deg) <= 90, "origin_latitude_deg", "must be in -90..90")
        require(abs(self.origin_longitude_deg) <= 180, "origin_longitude_deg",
                "must be in -180..180")
        require(self.receive_buffer_bytes > 0, "receive_buffer_bytes", "must be positive")
        require(self.link_loss_s > self.heartbeat_period_s, "link_loss_s",
                "must be longer than heartbeat_period_s")


@dataclass(frozen=True, slots=True)
class MavlinkEndpoint:
    """Where the link's socket listens, or where it sends to."""

    mode: Literal["listen", "connect"]
    host: str
    port: int

    def describe(self) -> str:
        verb = "listening on" if self.mode == "listen" else "sending to"
        return f"{verb} udp {self.host}:{self.port}"


def parse_uri(uri: str, base: MavlinkParams | None = None,
              ) -> tuple[MavlinkEndpoint, MavlinkParams]:
    """Split a `mavlink+udp://HOST:PORT?mode=...&key=value` URI (see the module note)."""
    parts = urlsplit(uri)
    if parts.scheme != SCHEME:
        raise InputError(f"{uri!r}: not a {SCHEME}:// URI")
    try:
        port = parts.port or DEFAULT_PORT
    except ValueError:
        raise InputError(f"{uri!r}: the port must be a number in 0..65535") from None
    pairs = query_pairs(parts.query)
    mode = pairs.pop(MODE_KEY, "listen")
    if mode not in ("listen", "connect"):
        raise InputError(f"{uri!r}: mode must be listen or connect, got {mode!r}")
    host = parts.hostname or "127.0.0.1"
    table = typed_query(uri, pairs, query_fields(MavlinkParams), also_known=(MODE_KEY,))
    params = build(MavlinkParams, table, source=uri, where="link URI",
                   base=base or MavlinkParams())
    return MavlinkEndpoint(typing.cast(Literal["listen", "connect"], mode), host, port), params
