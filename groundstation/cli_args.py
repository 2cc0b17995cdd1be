"""What the command lines of both programs (`groundstation`, `python -m sim_bridge`) share:
a parser whose every error is one line, and argument types that check ports, addresses and
numbers where argparse reads them, so a bad value is named by its option (exit status 2).
"""

from __future__ import annotations

import argparse
import ipaddress
import math
from collections.abc import Callable
from typing import NoReturn

EXIT_BAD_INPUT = 2


class OneLineParser(argparse.ArgumentParser):
    """`argparse.ArgumentParser`, with an error as one line (`prog: error: ...`, the program
    named as in its other errors: `python -m sim_bridge` is `sim_bridge`), no usage."""

    def error(self, message: str) -> NoReturn:
        name = self.prog.removeprefix("python -m ")
        self.exit(EXIT_BAD_INPUT, f"{name}: error: {message} (see --help)\n")


def port_number(text: str) -> int:
    """A UDP or TCP port to listen on: 0 (any free one) to 65535."""
    if not text.strip().isdigit() or not 0 <= int(text) <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port in 0..65535, got {text!r}")
    return int(text)


def ipv4_address(text: str) -> str:
    """An IPv4 address in dotted form (an address to bind: no name to resolve)."""
    try:
        return str(ipaddress.IPv4Address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an IPv4 address, got {text!r}") from None


def positive_float(text: str) -> float:
    """A finite number above 0 (a duration, a rate)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


_NETWORK_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")


def zenoh_endpoint(text: str) -> str:
    """A zenoh locator, `tcp/HOST:PORT` (or udp, tls, quic, ws; `unixsock-stream/PATH`), with
    the port in 0..65535: zenoh itself reports a bad one only when the session opens."""
    protocol, _, address = text.partition("/")
    address = address.split("?", 1)[0].split("#", 1)[0]
    if protocol == "unixsock-stream" and address:
        return text
    host, _, port_text = address.rpartition(":")
    if (protocol not in _NETWORK_PROTOCOLS or not host or not port_text.isdigit()
            or not 0 <= int(port_text) <= 65535):
        raise argparse.ArgumentTypeError(
            f"expected a zenoh endpoint like tcp/127.0.0.1:7447 (port 0..65535), got {text!r}")
    return text


def number_in(least: float, most: float) -> Callable[[str], float]:
    """An argparse type: a finite number in [least, most]."""

    def number(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not least <= value <= most:  # NaN fails both
            raise argparse.ArgumentTypeError(f"expected a number in [{least:g}, {most:g}], "
                                             f"got {text!r}")
        return value

    number.__name__ = "number"  # argparse names the type in its messages
    return number


def count(text: str) -> int:
    """A whole number of things, 0 or more."""
    if not text.strip().isdigit():
        raise argparse.ArgumentTypeError(f"expected a whole number 0 or more, got {text!r}")
    return int(text)
