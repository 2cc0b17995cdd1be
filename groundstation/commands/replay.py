"""`groundstation replay LOG`: redraw a flight's plot and summary from its flight log
(`flight.jsonl`, or the same records kept in `flight.mcap`: docs/mcap.md).

The summary is computed from the log's records exactly as `groundstation fly` computed it
when the flight ended, so replaying a log prints what `fly` printed (with `--json`, the same
object). The plot goes to `--png FILE`, by default next to the log (`flight.png` for
`flight.jsonl`, the file `fly` wrote).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from groundstation.errors import InputError
from groundstation.plots.flight import save_flight_png
from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.mcap_log import read_mcap_records
from groundstation.runtime.summary import format_summary, summarize


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=Path, metavar="LOG",
                        help="flight log (flight.jsonl, or flight.mcap)")
    parser.add_argument("--png", type=Path, metavar="FILE",
                        help="where to draw the plot (default: LOG with the suffix .png)")
    parser.add_argument("--json", action="store_true", help="print the summary as one JSON object")


def run(args: argparse.Namespace) -> int:
    records = (read_mcap_records(args.log) if args.log.suffix == ".mcap"
               else list(read_flight_log(args.log)))
    if not records or records[0]["kind"] != "header":
        raise InputError(f"{args.log}: not a flight log (no header record first)")
    png = args.png if args.png is not None else args.log.with_suffix(".png")
    save_flight_png(png, records)
    summary = summarize(records, log=str(args.log), plot=str(png))
    print(json.dumps(summary) if args.json else format_summary(summary))
    return 0
