"""Placeholder until the plan command lands."""

import argparse

HELP = "(plan: not yet available)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    del parser


def run(args: argparse.Namespace) -> int:
    del args
    raise SystemExit("plan is not yet available")
