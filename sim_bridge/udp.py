"""The emulator's UDP port: the ground station's datagram endpoint with a sync send path.

Every port of the emulator (the MAVLink vehicle's, the AR.Drone's AT and navdata ports) is a
`UdpSocket` opened with `groundstation.link.datagram.open_udp` (the project's one asyncio
datagram protocol). What this adds for a vehicle: it is bound before its receiver exists
(the firmware takes `send` at construction), so `receive_with(on_datagram)` names the
receiver later, which gets `(data, (host, port))`; `send` is synchronous (the firmware's
rules send from plain calls); socket errors (e.g. ICMP port unreachable while no ground
station listens yet) are counted in `errors` instead of ending anything.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from groundstation.link.datagram import open_udp
from sim_bridge.protocols import Address

OnDatagram = Callable[[bytes, Address], None]


def _drop(data: bytes, addr: Address) -> None:
    """What a socket does with a datagram before `receive_with` names its receiver."""


class UdpSocket:
    """A bound UDP port: `receive_with` names the receiver, `send` sends, `errors` counts
    what the socket reported."""

    def __init__(self) -> None:
        self._transport: asyncio.DatagramTransport | None = None
        self._on_datagram: OnDatagram = _drop
        self.errors = 0

    def _deliver(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))

    def _count_error(self, exc: Exception) -> None:
        self.errors += 1

    def _bound(self) -> asyncio.DatagramTransport:
        assert self._transport is not None, "not bound: use bind_udp()"
        return self._transport

    @property
    def address(self) -> Address:
        host, port = self._bound().get_extra_info("sockname")[:2]
        return str(host), int(port)

    def receive_with(self, on_datagram: OnDatagram) -> None:
        """Hand every datagram from now on to `on_datagram`."""
        self._on_datagram = on_datagram

    def send(self, data: bytes, addr: Address) -> None:
        self._bound().sendto(data, addr)

    def close(self) -> None:
        self._bound().close()


async def bind_udp(host: str, port: int) -> UdpSocket:
    """A `UdpSocket` bound to IPv4 (host, port) (port 0: any free one). OSError if it is busy."""
    udp = UdpSocket()
    udp._transport = await open_udp(udp._deliver, udp._count_error, local=(host, port))
    return udp
