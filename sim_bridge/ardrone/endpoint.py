"""The AR.Drone 2.0 on its own ports, and the command line's `--protocol ardrone` entry.

`open_ardrone` binds the drone's ports (spec `ardrone-protocol.md`): AT commands on UDP
`port_base + 6` (5556), navdata on UDP `port_base + 4` (5554), video on TCP `port_base + 5`
(5555), on 127.0.0.1 by default, and serves there the firmware's rules (`ArdroneVehicle`,
`sim_bridge.ardrone.firmware`) and the bottom camera's H.264 stream (`ArdroneVideo`,
`sim_bridge.ardrone.video`). `ArdroneEndpoint` is what the runner schedules, describes and
counts.
"""

from __future__ import annotations

import argparse
import asyncio
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.link.ardrone.config import (
    AT_OFFSET,
    NAVDATA_OFFSET,
    PORT_BASE,
    VIDEO_CHANNEL_BOTTOM,
    VIDEO_OFFSET,
)
from sim_bridge.ardrone.firmware import ArdroneEmulatorParams, ArdroneVehicle
from sim_bridge.ardrone.video import ArdroneVideo
from sim_bridge.drone import SimDrone
from sim_bridge.protocols import VideoStream, add_bind_argument
from sim_bridge.runner import Runner
from sim_bridge.udp import UdpSocket, bind_udp


@dataclass
class ArdroneEndpoint:
    """The vehicle and its video on their sockets; one `Endpoint` for the runner."""

    vehicle: ArdroneVehicle
    video: ArdroneVideo
    at_socket: UdpSocket
    navdata_socket: UdpSocket
    video_server: asyncio.Server

    @property
    def ports(self) -> tuple[int, int, int]:
        """(AT, navdata, video) ports, as bound."""
        return (
            self.at_socket.address[1],
            self.navdata_socket.address[1],
            int(self.video_server.sockets[0].getsockname()[1]),
        )

    @property
    def host(self) -> str:
        return self.at_socket.address[0]

    def next_due_s(self) -> float:
        return min(self.vehicle.next_due_s(), self.video.next_due_s())

    def pump(self, t_s: float) -> None:
        self.vehicle.pump(t_s)
        self.video.pump(t_s)

    def describe(self) -> list[str]:
        at, navdata, video = self.ports
        host = self.host
        return [
            f"ardrone: AT udp {host}:{at}, navdata udp {host}:{navdata}, video tcp "
            f"{host}:{video} (H.264 in PaVE; video:video_channel 1 = the bottom camera)"
        ]

    def counters(self) -> dict[str, int]:
        return {
            **self.vehicle.counters_dict(),
            **self.video.counters.as_dict(),
            "rx_socket_errors": self.at_socket.errors + self.navdata_socket.errors,
        }

    def close(self) -> None:
        self.video.close()
        self.video_server.close()
        self.at_socket.close()
        self.navdata_socket.close()


async def open_ardrone(
    sim: SimDrone,
    *,
    host: str,
    port_base: int,
    now: Callable[[], float],
    params: ArdroneEmulatorParams | None = None,
) -> ArdroneEndpoint:
    """Bind the three ports at `port_base` + 6 / + 4 / + 5 (0: any free ones, see `ports`)
    and serve the drone there. OSError if a port is busy."""
    def port(offset: int) -> int:
        return 0 if port_base == 0 else port_base + offset

    p = params or ArdroneEmulatorParams()
    at_socket = await bind_udp(host, port(AT_OFFSET))
    try:
        navdata_socket = await bind_udp(host, port(NAVDATA_OFFSET))
    except OSError:
        at_socket.close()
        raise
    vehicle = ArdroneVehicle(sim, send_navdata=navdata_socket.send, now=now, params=p)
    at_socket.receive_with(lambda data, addr: vehicle.receive_at(data))
    navdata_socket.receive_with(lambda data, addr: vehicle.receive_wake_up(addr))
    video = ArdroneVideo(sim, lambda: vehicle.video_channel == VIDEO_CHANNEL_BOTTOM,
                         p.video_max_backlog_bytes)
    try:
        server = await asyncio.get_running_loop().create_server(
            video.protocol, host, port(VIDEO_OFFSET))
    except OSError:
        at_socket.close()
        navdata_socket.close()
        raise
    return ArdroneEndpoint(vehicle, video, at_socket, navdata_socket, server)


# ----- the command line's protocol entry (see sim_bridge.protocols) ------------------------

HELP = "an AR.Drone 2.0 (AT commands, navdata, H.264 video in PaVE) on its own ports"
MJPEG_CAMERA = False  # the video goes out on the drone's own TCP port


def _port_base(text: str) -> int:
    """`--ardrone-port-base` as an argparse type: 0, or a base whose ports all exist."""
    if not text.isdigit() or not (int(text) == 0 or 1 <= int(text) <= 65535 - AT_OFFSET):
        raise argparse.ArgumentTypeError(
            f"expected 0 or a number in 1..{65535 - AT_OFFSET}, got {text!r}")
    return int(text)


def add_arguments(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--ardrone-port-base",
        type=_port_base,
        default=PORT_BASE,
        metavar="N",
        help=f"AT on udp N+{AT_OFFSET}, navdata on udp N+{NAVDATA_OFFSET}, video on tcp "
        f"N+{VIDEO_OFFSET} (default {PORT_BASE}: the drone's 5556, 5554, 5555; 0: any free "
        "ports, printed)",
    )
    add_bind_argument(group, "ardrone", "the drone")


async def open_endpoint(
    args: argparse.Namespace, sim: SimDrone, runner: Runner, video: VideoStream | None
) -> ArdroneEndpoint:
    """The drone on its ports; `video` (the MJPEG camera's advert) is not used: the AR.Drone
    streams its own H.264 on the video port."""
    del video
    return await open_ardrone(
        sim, host=args.ardrone_bind, port_base=args.ardrone_port_base, now=runner.sync
    )
