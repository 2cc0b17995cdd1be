"""Placeholder until the tune command lands."""

import argparse

HELP = "(tune: not yet available)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    del parser


def run(args: argparse.Namespace) -> int:
    del args
    raise SystemExit("tune is not yet available")
