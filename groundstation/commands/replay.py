"""`groundstation replay LOG`: redraw a flight's plot and summary from its flight log
(`flight.jsonl`, or the same records kept in `flight.mcap`: docs/mcap.md), and with `--view`
play the flight back into the live page.

The summary is computed from the log's records exactly as `groundstation fly` computed it
when the flight ended, so replaying a log prints what `fly` printed (with `--json`, the same
object). The plot goes to `--png FILE`, by default next to the log (`flight.png` for
`flight.jsonl`, the file `fly` wrote).

`--view` then serves the page of `groundstation view` on 127.0.0.1 (`--view-port`) and, from
the first page that connects, plays the log's records to it as the bus payloads the flight
published (`groundstation.view.playback`), at `--speed` 1x, 4x or max. It serves on after the
end until Ctrl-C, or for `--serve-after-s` more seconds.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import sys
from pathlib import Path
from typing import Any

from groundstation.cli_args import number_in
from groundstation.errors import InputError
from groundstation.localization.pattern import FloorPattern
from groundstation.localization.settings import load_localization
from groundstation.plots.flight import save_flight_png
from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.mcap_log import read_mcap_records
from groundstation.runtime.summary import format_summary, summarize
from groundstation.view import SPEEDS, add_port_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, metavar="LOG",
                        help="flight log (flight.jsonl, or flight.mcap)")
    parser.add_argument("--png", type=Path, metavar="FILE",
                        help="where to draw the plot (default: LOG with the suffix .png)")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    parser.add_argument("--view", action="store_true",
                        help="then play the flight back into the live page (the page starts "
                             "when it first connects; Ctrl-C ends it)")
    add_port_argument(parser, "--view-port")
    parser.add_argument("--speed", choices=SPEEDS, default="1x",
                        help="--view's pace: 1x the flight's own, 4x, or max (as fast as the "
                             "page takes it); default 1x")
    parser.add_argument("--serve-after-s", type=number_in(0.0, math.inf), metavar="S",
                        help="with --view: stop serving S seconds after the flight was played "
                             "(default: serve until Ctrl-C)")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="with --view: the config whose floor's tile grid to draw (default "
                             "the log's own, or the built-in for a log without one)")


def run(args: argparse.Namespace) -> int:
    floor = load_localization(args.config).pattern  # a bad --config is said before anything
    records = (read_mcap_records(args.log) if args.log.suffix == ".mcap"
               else list(read_flight_log(args.log)))
    if not records or records[0]["kind"] != "header":
        raise InputError(f"{args.log}: not a flight log (no header record first)")
    png = args.png if args.png is not None else args.log.with_suffix(".png")
    save_flight_png(png, records)
    summary = summarize(records, log=str(args.log), plot=str(png))
    print(json.dumps(summary) if args.json else format_summary(summary), flush=True)
    if args.view:
        _view(args, records, floor)
    return 0


def _view(args: argparse.Namespace, records: list[dict[str, Any]], floor: FloorPattern) -> None:
    from groundstation.runtime.records import floor_from_header, scenario_from_snapshot
    from groundstation.view.playback import Playback, timeline
    from groundstation.view.server import ViewServer, room_payload

    where = str(args.log)
    scenario = scenario_from_snapshot(records[0]["scenario"], where)
    floor = (floor_from_header(records[0], where) if args.config is None else None) or floor
    playback = Playback(timeline(records, where), SPEEDS[args.speed])
    server = ViewServer(room_payload(scenario, floor), playback, port=args.view_port)

    async def serve() -> None:
        async with server:
            print(f"view: {server.url} (replaying {args.log} at {args.speed} once a page "
                  "connects; Ctrl-C ends it)", file=sys.stderr, flush=True)
            await playback.finished.wait()
            print(f"replay: {playback.played} payloads played", file=sys.stderr, flush=True)
            if args.serve_after_s is None:
                await asyncio.Event().wait()  # until Ctrl-C
            await asyncio.sleep(args.serve_after_s)

    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(serve())
