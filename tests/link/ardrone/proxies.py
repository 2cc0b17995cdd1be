"""Loopback proxies that can cut a link: a UDP relay (AT, navdata) and a TCP relay (video).

The ground station talks to the proxy's port as if it were the drone's; the proxy relays to
the real port and back, and drops whatever crosses a direction that is cut, or closes every
TCP connection it carries.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any, Self

Address = tuple[str, int]


class _Relay(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Any) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        pass  # a relay has nobody to tell


class UdpProxy:
    """Client -> proxy port -> `target`; the target's answers go back to the last client."""

    def __init__(self, target: Address) -> None:
        self.target = target
        self.uplink_cut = False
        self.downlink_cut = False
        self.dropped = 0
        self._front: asyncio.DatagramTransport | None = None
        self._back: asyncio.DatagramTransport | None = None
        self._client: Address | None = None

    async def __aenter__(self) -> Self:
        loop = asyncio.get_running_loop()
        self._front, _ = await loop.create_datagram_endpoint(
            lambda: _Relay(self._from_client), local_addr=("127.0.0.1", 0))
        self._back, _ = await loop.create_datagram_endpoint(
            lambda: _Relay(self._from_target), local_addr=("127.0.0.1", 0))
        return self

    async def __aexit__(self, *exc: object) -> None:
        for transport in (self._front, self._back):
            if transport is not None:
                transport.close()

    @property
    def port(self) -> int:
        assert self._front is not None
        return int(self._front.get_extra_info("sockname")[1])

    def _from_client(self, data: bytes, addr: Address) -> None:
        self._client = addr
        if self.uplink_cut:
            self.dropped += 1
        elif self._back is not None:
            self._back.sendto(data, self.target)

    def _from_target(self, data: bytes, addr: Address) -> None:
        if self.downlink_cut or self._client is None:
            self.dropped += 1
        elif self._front is not None:
            self._front.sendto(data, self._client)


class TcpProxy:
    """Client -> proxy port -> `target`, byte for byte; `cut()` closes every connection."""

    def __init__(self, target: Address) -> None:
        self.target = target
        self.connections = 0
        self._server: asyncio.Server | None = None
        self._pumps: set[asyncio.Task[None]] = set()
        self._writers: list[asyncio.StreamWriter] = []

    async def __aenter__(self) -> Self:
        self._server = await asyncio.start_server(self._accept, "127.0.0.1", 0)
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self._server is not None
        self._server.close()
        self.cut()
        for task in list(self._pumps):
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    @property
    def port(self) -> int:
        assert self._server is not None
        return int(self._server.sockets[0].getsockname()[1])

    def cut(self) -> None:
        for writer in self._writers:
            writer.close()
        self._writers.clear()

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.target)
        except OSError:
            writer.close()
            return
        self.connections += 1
        self._writers += [writer, up_writer]
        for source, sink in ((reader, up_writer), (up_reader, writer)):
            task = asyncio.create_task(self._pump(source, sink))
            self._pumps.add(task)
            task.add_done_callback(self._pumps.discard)

    async def _pump(self, source: asyncio.StreamReader, sink: asyncio.StreamWriter) -> None:
        try:
            while chunk := await source.read(65536):
                sink.write(chunk)
                await sink.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            sink.close()
