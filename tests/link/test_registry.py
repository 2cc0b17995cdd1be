"""The explicit link-scheme registry."""

from __future__ import annotations

import pytest

from groundstation.errors import InputError
from groundstation.link.loopback import loopback_pair
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import SCHEME
from groundstation.link.registry import LinkRegistry
from groundstation.ports import DroneLink


def registry() -> LinkRegistry:
    reg = LinkRegistry()
    reg.register(SCHEME, MavlinkUdpLink.from_uri)
    reg.register("loop", lambda uri: loopback_pair()[0])
    return reg


def test_a_known_scheme_builds_its_link() -> None:
    link: DroneLink = registry().create("mavlink+udp://127.0.0.1:14560?mode=connect")
    assert isinstance(link, MavlinkUdpLink)
    assert link.endpoint.mode == "connect" and link.endpoint.port == 14560


@pytest.mark.parametrize(("uri", "message"), [
    ("ardrone://127.0.0.2", r"unknown link scheme 'ardrone://'.*known: loop://, mavlink\+udp://"),
    ("127.0.0.1:14550", "no link scheme"),
])
def test_an_unknown_scheme_lists_the_known_ones(uri: str, message: str) -> None:
    with pytest.raises(InputError, match=message):
        registry().create(uri)


def test_a_scheme_registers_once() -> None:
    reg = registry()
    with pytest.raises(ValueError, match="already"):
        reg.register("loop", lambda uri: loopback_pair()[0])
    assert reg.schemes == ("loop", "mavlink+udp")
