"""`groundstation view`: the live map of every vehicle on the zenoh bus, in the browser.

    groundstation view [--port N] [--scenario FILE] [--config FILE] [--connect ENDPOINT]
                       [--zenoh-config FILE] [--key FILE] [--duration-s S]

Serves one page on 127.0.0.1 (`groundstation.view.server`; docs/view.md) and prints its
address. The room and tile grid come from the scenario (the bus does not carry them); the
rest, live, from the bus. The page's goal, land and abort are signed with the operator key.
Ctrl-C ends it. `groundstation fly --view` starts the same server beside a flight.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import sys
from pathlib import Path

from groundstation.bus import credential
from groundstation.cli_args import number_in
from groundstation.commands.watch import add_connection_arguments
from groundstation.view import add_port_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_argument(parser, "--port")
    parser.add_argument("--scenario", type=Path, metavar="FILE",
                        help="the room to draw (default the one `fly` flies)")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="the config the flight runs with (its floor's tile grid)")
    add_connection_arguments(parser)
    parser.add_argument("--key", type=Path, metavar="FILE",
                        help="the operator key file (default "
                             "$XDG_CONFIG_HOME/groundstation/operator.key)")
    parser.add_argument("--duration-s", type=number_in(0.0, math.inf), default=0.0,
                        help="stop serving after this many seconds (default: until Ctrl-C)")


def run(args: argparse.Namespace) -> int:
    from groundstation.commands.fly import scenario_path
    from groundstation.runtime.setup import load_setup
    from groundstation.view.bus_source import BusSource
    from groundstation.view.server import ViewServer, room_payload

    setup = load_setup(scenario_path(args.scenario), args.config)
    key = credential.load_or_create_key(args.key or credential.default_key_path())
    source = BusSource(connect=args.connect or [], operator_key=key,
                       zenoh_config_file=args.zenoh_config)
    server = ViewServer(room_payload(setup.scenario, setup.localization.pattern), source,
                        port=args.port)

    async def serve() -> None:
        async with server:
            print(f"view: {server.url} (Ctrl-C ends it)", file=sys.stderr, flush=True)
            if args.duration_s:
                await asyncio.sleep(args.duration_s)
            else:
                await asyncio.Event().wait()  # until Ctrl-C

    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(serve())
    print(f"view: {server.forwarded} bus messages forwarded"
          + (f"; {server.malformed} malformed ignored" if server.malformed else ""),
          file=sys.stderr)
    return 0


if __name__ == "__main__":  # also runnable as `python -m groundstation.commands.view`
    from groundstation.cli import main

    sys.exit(main(["view", *sys.argv[1:]]))
