"""The live map in the browser: `server` (aiohttp, loopback) and the page under `static/`.

This module stays light (`fly`, `view` and `replay` build their options from it); the server and
its libraries are imported only when a page is served.
"""

from __future__ import annotations

import argparse

from groundstation.cli_args import port_number

DEFAULT_PORT = 8765
SPEEDS = {"1x": 1.0, "4x": 4.0, "max": float("inf")}  # `replay --speed`: log s per wall s


def add_port_argument(parser: argparse.ArgumentParser, flag: str) -> None:
    """The page's port option (`view --port`, `fly --view-port`)."""
    parser.add_argument(flag, type=port_number, default=DEFAULT_PORT, metavar="N",
                        help=f"serve the page on 127.0.0.1:N (default {DEFAULT_PORT}; 0: any "
                             "free port)")
