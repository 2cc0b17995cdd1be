"""`BusParams`: the `[runtime.zenoh]` table, a value (no zenoh import), so the runtime's
parameters load without the bus library. `zenoh_bus` turns it into a zenoh session config.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Literal

from groundstation.config import require

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
MAX_CAMERA_RATE_HZ = 15.0  # the tick's rate: the worker reads about one frame a tick
_ENDPOINT = re.compile(r"(tcp|udp|tls|quic|ws|unixsock-stream)/\S+")


@dataclass(frozen=True, slots=True)
class BusParams:
    listen: tuple[str, ...] = (DEFAULT_ENDPOINT,)
    connect: tuple[str, ...] = ()
    mode: Literal["peer", "client"] = "peer"
    multicast_scouting: bool = False
    zenoh_config_file: str = ""  # a zenoh JSON5 config applied first (TLS, auth, ACL)
    outbox_size: int = 256  # queued payloads before the oldest is dropped
    command_queue_size: int = 16  # accepted commands the runtime has not taken yet
    # Commands must be signed with the operator key (groundstation.bus.credential); "" is
    # $XDG_CONFIG_HOME/groundstation/operator.key. false only behind zenoh's own access control.
    require_operator_key: bool = True
    operator_key_file: str = ""
    command_rate_hz: float = 20.0  # signed commands a second per vehicle, on average ...
    command_burst: int = 5  # ... and at once; beyond, the reply says "rate limited"
    # Bottom-camera JPEGs a second on groundstation/<vehicle>/camera and in flight.mcap; 0 is
    # off. Low: each costs a JPEG encode in the localization worker and ~10 KB on the bus.
    camera_rate_hz: float = 2.0

    def __post_init__(self) -> None:
        for key in ("listen", "connect"):
            for endpoint in getattr(self, key):
                require(bool(_ENDPOINT.fullmatch(endpoint)), key,
                        f"{endpoint!r} is not a zenoh endpoint like {DEFAULT_ENDPOINT!r}")
        require(bool(self.listen or self.connect), "listen",
                "give at least one endpoint to listen on or connect to")
        require(self.outbox_size > 0, "outbox_size", "must be positive")
        require(self.command_queue_size > 0, "command_queue_size", "must be positive")
        require(0 < self.command_rate_hz < math.inf, "command_rate_hz",
                "must be a positive number")
        require(self.command_burst > 0, "command_burst", "must be positive")
        require(0 <= self.camera_rate_hz <= MAX_CAMERA_RATE_HZ, "camera_rate_hz",
                f"must be in 0..{MAX_CAMERA_RATE_HZ:g} (0: off)")
