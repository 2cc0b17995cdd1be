"""The explicit registry of link URI schemes: `mavlink+udp://...`, `sim://`, `ardrone://...`.

Entry points build one, register the adapters they offer, and open the user's URI through
it; nothing registers itself on import and there is no global list. An unknown scheme is an
`InputError` naming it and the schemes that are known.
"""

from __future__ import annotations

from collections.abc import Callable
from urllib.parse import urlsplit

from groundstation.errors import InputError
from groundstation.ports import DroneLink

LinkFactory = Callable[[str], DroneLink]
"""Builds a (not yet connected) link from its full URI; raises InputError for a bad URI."""


class LinkRegistry:
    """URI scheme -> link factory."""

    def __init__(self) -> None:
        self._factories: dict[str, LinkFactory] = {}

    def register(self, scheme: str, factory: LinkFactory) -> None:
        if scheme in self._factories:
            raise ValueError(f"link scheme {scheme!r} is registered already")
        self._factories[scheme] = factory

    @property
    def schemes(self) -> tuple[str, ...]:
        return tuple(sorted(self._factories))

    def create(self, uri: str) -> DroneLink:
        """The link for `uri`; enter it (`async with`) to connect."""
        scheme = urlsplit(uri).scheme if "://" in uri else ""
        factory = self._factories.get(scheme)
        if factory is None:
            known = ", ".join(f"{s}://" for s in self.schemes) or "none registered"
            what = f"unknown link scheme {scheme + '://'!r}" if scheme else "no link scheme"
            raise InputError(f"{what} in {uri!r} (known: {known})")
        return factory(uri)
