"""`BusParams`: the `[runtime.zenoh]` table, a value (no zenoh import), so the runtime's
parameters load without the bus library. `zenoh_bus` turns it into a zenoh session config.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from groundstation.config import require

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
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

    def __post_init__(self) -> None:
        for key in ("listen", "connect"):
            for endpoint in getattr(self, key):
                require(bool(_ENDPOINT.fullmatch(endpoint)), key,
                        f"{endpoint!r} is not a zenoh endpoint like {DEFAULT_ENDPOINT!r}")
        require(bool(self.listen or self.connect), "listen",
                "give at least one endpoint to listen on or connect to")
        require(self.outbox_size > 0, "outbox_size", "must be positive")
        require(self.command_queue_size > 0, "command_queue_size", "must be positive")
