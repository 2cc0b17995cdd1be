"""`groundstation paper`: regenerate the paper's evaluation into one folder.

    groundstation paper [--out DIR] [--quick]

Eq. (1) plant steps and the emulator stepped against them through the real MAVLink link
(about 30 s in real time over UDP on 127.0.0.1), eq. (8) loops (`tune`), Figs. 6, 7, 9,
10 (the planner), 12 (the compensation field), 13 (known, sensed and inflated obstacles) and
14 (a lockstep flight, `fly --fast`), with fixed seeds, then report.md (one table: claim,
figure, measured number, whether it holds) and results.json. `--quick` draws one Fig. 9
room and a coarser Fig. 12.
The exit status is 0 whatever the claims' outcomes (a claim not holding is a result).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from groundstation.errors import InputError

DEFAULT_OUT = Path("paper")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, metavar="DIR", default=DEFAULT_OUT,
                        help=f"folder for the figures and the report (default ./{DEFAULT_OUT})")
    parser.add_argument("--quick", action="store_true",
                        help="a reduced set: one Fig. 9 room, a coarser Fig. 12 grid")


def run(args: argparse.Namespace) -> int:
    out: Path = args.out
    _make_folder(out)
    # Imported here: every `groundstation` command imports this module to list it.
    from groundstation.paper.sections import regenerate

    began = time.perf_counter()
    report, claims = regenerate(out, quick=args.quick)
    for claim in claims:
        print(f"{'holds' if claim.holds else 'DOES NOT HOLD':<14}{claim.figure:<34}"
              f"{claim.measure}")
    print(f"{report} ({time.perf_counter() - began:.0f} s)")
    return 0


def _make_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot make the folder: {exc.strerror or exc}") from None
    if not out.is_dir():
        raise InputError(f"--out {out}: not a folder")
