"""Placeholder until the localize command lands."""

import argparse

HELP = "(localize: not yet available)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    del parser


def run(args: argparse.Namespace) -> int:
    del args
    raise SystemExit("localize is not yet available")
