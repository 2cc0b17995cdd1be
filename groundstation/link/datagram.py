"""The one asyncio UDP endpoint every adapter opens (pymavlink's blocking sockets stay out).

`open_udp` binds a datagram endpoint whose protocol hands datagrams and socket errors to two
callbacks, with the receive buffer the adapter asks for; `resolve_ipv4` and `local_host_for`
pick the addresses: a drone on the loopback is answered from the loopback, any other from
every interface.
"""

from __future__ import annotations

import asyncio
import socket
from collections.abc import Callable
from typing import Any

OnDatagram = Callable[[bytes, Any], None]
OnSocketError = Callable[[Exception], None]


class DatagramCallbacks(asyncio.DatagramProtocol):
    """A UDP endpoint's protocol that hands datagrams and socket errors to two callbacks."""

    def __init__(self, on_datagram: OnDatagram, on_error: OnSocketError) -> None:
        self._on_datagram = on_datagram
        self._on_error = on_error

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        self._on_error(exc)


async def open_udp(on_datagram: OnDatagram, on_error: OnSocketError, *,
                   local: tuple[str, int], remote: tuple[str, int] | None = None,
                   receive_buffer_bytes: int | None = None) -> asyncio.DatagramTransport:
    """An IPv4 datagram endpoint bound to `local` (sending to `remote` when given).

    Raises `OSError` as the socket calls do; the adapter names the link in its error.
    """
    loop = asyncio.get_running_loop()
    transport, _ = await loop.create_datagram_endpoint(
        lambda: DatagramCallbacks(on_datagram, on_error), local_addr=local, remote_addr=remote,
        family=socket.AF_INET)
    if receive_buffer_bytes is not None:
        sock = transport.get_extra_info("socket")
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, receive_buffer_bytes)
    return transport


async def resolve_ipv4(host: str, port: int | None) -> tuple[str, int]:
    """The first IPv4 UDP address of `host` (raises `OSError` when it does not resolve)."""
    infos = await asyncio.get_running_loop().getaddrinfo(
        host, port, family=socket.AF_INET, type=socket.SOCK_DGRAM)
    address = infos[0][4]
    return str(address[0]), int(address[1])


def local_host_for(ip: str) -> str:
    """Where to bind to reach `ip`: the loopback for a loopback peer, else every interface."""
    return "127.0.0.1" if ip.startswith("127.") else "0.0.0.0"
