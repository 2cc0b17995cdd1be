"""The wire protocols the emulator speaks: an explicit registry, name -> module.

A protocol module exposes:

- `HELP`: one line for `--help`;
- `MJPEG_CAMERA`: whether the bottom camera is served as MJPEG over HTTP beside it (a
  MAVLink camera's way) or the protocol carries its own video (the AR.Drone's H.264);
- `add_arguments(group)`: its own command-line options (prefixed with its name);
- `async open_endpoint(args, sim, runner, video) -> Endpoint`: bind its sockets (an
  `OSError` when a port is busy) and return the endpoint, which the runner then drives;
  `video` is the MJPEG camera's `VideoStream` advertisement when one is served beside it.

A new protocol joins by adding one line here and one module.
"""

from __future__ import annotations

import argparse
import importlib
import math
from dataclasses import dataclass
from types import ModuleType
from typing import Protocol

from groundstation.cli_args import ipv4_address
from groundstation.localization.camera import CameraModel

PROTOCOLS: dict[str, str] = {
    "mavlink": "sim_bridge.mavlink.endpoint",
    "ardrone": "sim_bridge.ardrone.endpoint",
}
DEFAULT_PROTOCOL = "mavlink"

Address = tuple[str, int]
"""A UDP peer: (host, port)."""


class Endpoint(Protocol):
    """A vehicle on the wire: scheduled by the runner, described and counted for the user."""

    def next_due_s(self) -> float: ...

    def pump(self, t_s: float) -> None: ...

    def describe(self) -> list[str]: ...

    def counters(self) -> dict[str, int]: ...

    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class VideoStream:
    """What a protocol advertises for the bottom camera (MAVLink: VIDEO_STREAM_INFORMATION)."""

    uri: str
    framerate_hz: float
    width_px: int
    height_px: int
    hfov_deg: float

    @classmethod
    def of_camera(cls, uri: str, model: CameraModel, framerate_hz: float) -> VideoStream:
        """The advertisement of a camera served at `uri` (the pinhole's horizontal FOV)."""
        hfov_deg = math.degrees(2 * math.atan(model.width_px / 2 / model.fx_px))
        return cls(uri, framerate_hz, model.width_px, model.height_px, hfov_deg)


def protocol_module(name: str) -> ModuleType:
    """The module of protocol `name` (a KeyError for an unknown name)."""
    return importlib.import_module(PROTOCOLS[name])


def add_bind_argument(group: argparse._ArgumentGroup, protocol: str, listener: str) -> None:
    """`--{protocol}-bind HOST`: the address `listener` listens on, 127.0.0.1 by default."""
    group.add_argument(
        f"--{protocol}-bind",
        default="127.0.0.1",
        type=ipv4_address,
        metavar="HOST",
        help=f"address {listener} listens on (default 127.0.0.1)",
    )


def parse_address(text: str) -> Address:
    """`HOST:PORT` of a peer as an argparse type: a host name, or a valid IPv4 address when
    it is written as one, and a port in 1..65535 (nothing can be sent to port 0)."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT with a port in 1..65535, "
                                         f"got {text!r}")
    if host.replace(".", "").isdigit():
        ipv4_address(host)
    return host, int(port)
