"""The `groundstation` command: one sub-command per module under `groundstation.commands`.

Each command module exposes `add_arguments(parser)` and `run(args) -> int`; its one-line help
is in `COMMANDS`, so `groundstation --help` imports no command, and a run imports only its
own (start-up stays well under a second: no scipy, matplotlib, cv2 or zenoh unless used).
A `GroundstationError` (bad config, bad input, a link that fails) is printed as one line
naming what was wrong and exits 2, with no traceback; anything else is a bug and keeps its.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Iterable, Sequence
from types import ModuleType
from typing import NamedTuple

from groundstation import __version__
from groundstation.cli_args import OneLineParser
from groundstation.errors import GroundstationError


class Command(NamedTuple):
    """A sub-command: the module that runs it, and its help line (shown without importing it)."""

    module: str
    help: str


# The explicit registry of sub-commands: name -> module and one-line help.
COMMANDS: dict[str, Command] = {
    "plan": Command("groundstation.commands.plan",
                    "plan a scenario's path (MPFM, PFM or MPFM with the global layer) and "
                    "report it"),
    "localize": Command("groundstation.commands.localize",
                        "read the floor tiles in a bottom-camera image and print the drone's "
                        "pose"),
    "patterns": Command("groundstation.commands.patterns",
                        "write the floor's tiles at true scale (PDF) or an overview of the "
                        "floor (PNG)"),
    "tune": Command("groundstation.commands.tune",
                    "margins, crossover and step response of each control loop on the "
                    "identified plant"),
    "experiment": Command("groundstation.commands.experiment",
                          "fly an identification experiment (steps and PRBS per axis) and "
                          "write its excitation log"),
    "identify": Command("groundstation.commands.identify",
                        "fit eq. (1)'s plant per axis to an excitation log: gain, time "
                        "constant, dead time"),
    "fly": Command("groundstation.commands.fly",
                   "fly a scenario's mission: the in-process emulator by default, a MAVLink "
                   "vehicle or an AR.Drone 2.0"),
    "watch": Command("groundstation.commands.watch",
                     "print the live state of every vehicle on the zenoh bus"),
    "view": Command("groundstation.commands.view",
                    "serve the live map of every vehicle on the zenoh bus in the browser, "
                    "with goal, land and abort"),
    "cmd": Command("groundstation.commands.cmd",
                   "send a signed operator command (goal, land, abort, kill) over zenoh"),
    "replay": Command("groundstation.commands.replay",
                      "redraw a flight's plot and summary from its flight log"),
    "paper": Command("groundstation.commands.paper",
                     "regenerate the paper's figures and a report of its claims against "
                     "ours"),
}

EXIT_BAD_INPUT = 2


def build_parser(
    full: Iterable[str] = COMMANDS,
) -> tuple[argparse.ArgumentParser, dict[str, ModuleType]]:
    """The parser with every command listed; the commands in `full` imported, with their
    arguments (the others parse nothing: build them only for the command that runs)."""
    parser = OneLineParser(
        prog="groundstation",
        description="Fly a low-cost quadrotor through a room of known and unknown obstacles.",
    )
    parser.add_argument("--version", action="version", version=f"groundstation {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    wanted = set(full)
    modules: dict[str, ModuleType] = {}
    for name, command in COMMANDS.items():
        cmd_parser = sub.add_parser(name, help=command.help, description=command.help)
        if name in wanted:
            modules[name] = importlib.import_module(command.module)
            modules[name].add_arguments(cmd_parser)
    return parser, modules


def _command_named(argv: Sequence[str]) -> list[str]:
    """The command `argv` runs, if any: its first word (the options before it take no value)."""
    first = next((word for word in argv if not word.startswith("-")), None)
    return [first] if first in COMMANDS else []


# Small matrices and one frame at a time: BLAS and OpenMP worker threads only spin and compete
# with the control loop (and with the other vehicles' processes on a small machine). Read by
# numpy's BLAS when it loads, so set before any command imports it.
SINGLE_THREADED = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def main(argv: Sequence[str] | None = None) -> int:
    for name in SINGLE_THREADED:
        os.environ.setdefault(name, "1")
    words = sys.argv[1:] if argv is None else list(argv)
    parser, modules = build_parser(_command_named(words))
    try:
        args = parser.parse_args(words)
    except SystemExit as exc:  # a bad argument (one line, 2), --help or --version (0)
        return int(exc.code or 0)
    try:
        code: int = modules[args.command].run(args)
    except GroundstationError as exc:
        print(f"groundstation {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"groundstation {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`groundstation plan ... | head`): not an error of ours. Point
        # stdout at /dev/null so the interpreter's final flush does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return code


if __name__ == "__main__":
    sys.exit(main())
