"""The live map in the browser: `server` (aiohttp, loopback) and the page under `static/`.

This module stays light (`fly` and `view` build their port option from it); the server and
its libraries are imported only when a page is served.
"""

from __future__ import annotations

import argparse

from groundstation.cli_args import port_number

DEFAULT_PORT = 8765


def add_port_argument(parser: argparse.ArgumentParser, flag: str) -> None:
    """The page's port option (`view --port`, `fly --view-port`)."""
    parser.add_argument(flag, type=port_number, default=DEFAULT_PORT, metavar="N",
                        help=f"serve the page on 127.0.0.1:N (default {DEFAULT_PORT}; 0: any "
                             "free port)")
