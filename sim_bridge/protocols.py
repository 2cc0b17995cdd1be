"""The wire protocols the emulator speaks: an explicit registry, name -> module.

A protocol module exposes:

- `HELP`: one line for `--help`;
- `MJPEG_CAMERA`: whether the bottom camera is served as MJPEG over HTTP beside it (a
  MAVLink camera's way) or the protocol carries its own video (the AR.Drone's H.264);
- `add_arguments(group)`: its own command-line options (prefixed with its name);
- `async open_endpoint(args, sim, runner, video) -> Endpoint`: bind its sockets (an
  `OSError` when a port is busy) and return the endpoint, which the runner then drives.

A new protocol joins by adding one line here and one module.
"""

from __future__ import annotations

import argparse
import importlib
from types import ModuleType
from typing import Protocol

PROTOCOLS: dict[str, str] = {
    "mavlink": "sim_bridge.mavlink_vehicle",
    "ardrone": "sim_bridge.ardrone_vehicle",
}
DEFAULT_PROTOCOL = "mavlink"


class Endpoint(Protocol):
    """A vehicle on the wire: scheduled by the runner, described and counted for the user."""

    def next_due_s(self) -> float: ...

    def pump(self, t_s: float) -> None: ...

    def describe(self) -> list[str]: ...

    def counters(self) -> dict[str, int]: ...

    def close(self) -> None: ...


def protocol_module(name: str) -> ModuleType:
    """The module of protocol `name` (a KeyError for an unknown name)."""
    return importlib.import_module(PROTOCOLS[name])


def parse_address(text: str) -> tuple[str, int]:
    """`HOST:PORT` as an argparse type."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, int(port)
