"""Placeholder until the patterns command lands."""

import argparse

HELP = "(patterns: not yet available)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    del parser


def run(args: argparse.Namespace) -> int:
    del args
    raise SystemExit("patterns is not yet available")
