"""Free ports on 127.0.0.1, the only host the tests use.

A port is free when asked for; another process may take it before the test binds it, a race
small enough on a test machine that no retry is built in.
"""

from __future__ import annotations

import socket


def _free_port(kind: socket.SocketKind) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_udp_port() -> int:
    """A UDP port that was free on 127.0.0.1 a moment ago."""
    return _free_port(socket.SOCK_DGRAM)


def free_tcp_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago."""
    return _free_port(socket.SOCK_STREAM)
