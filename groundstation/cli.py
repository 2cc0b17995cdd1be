"""The `groundstation` command: one sub-command per module under `groundstation.commands`.

Each command module exposes `HELP` (one line), `add_arguments(parser)` and `run(args) -> int`.
A `GroundstationError` (bad config, bad input, a link that fails) is printed as one line
naming what was wrong and exits 2, with no traceback; anything else is a bug and keeps its.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from types import ModuleType

from groundstation import __version__
from groundstation.cli_args import OneLineParser
from groundstation.errors import GroundstationError

# The explicit registry of sub-commands: name -> module.
COMMANDS: dict[str, str] = {
    "plan": "groundstation.commands.plan",
    "localize": "groundstation.commands.localize",
    "patterns": "groundstation.commands.patterns",
    "tune": "groundstation.commands.tune",
    "fly": "groundstation.commands.fly",
    "watch": "groundstation.commands.watch",
    "cmd": "groundstation.commands.cmd",
    "replay": "groundstation.commands.replay",
}

EXIT_BAD_INPUT = 2


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, ModuleType]]:
    parser = OneLineParser(
        prog="groundstation",
        description="Fly a low-cost quadrotor through a room of known and unknown obstacles.",
    )
    parser.add_argument("--version", action="version", version=f"groundstation {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    modules: dict[str, ModuleType] = {}
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        modules[name] = module
        cmd_parser = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd_parser)
    return parser, modules


def main(argv: Sequence[str] | None = None) -> int:
    parser, modules = build_parser()
    try:
        args = parser.parse_args(argv)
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
