"""A claim of the paper, the figure that shows ours, the number that measures it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Claim:
    """One row of the report: `holds` is whether our number bears the paper's claim out."""

    key: str  # a stable name the test looks up
    claim: str
    figure: str  # the PNG's file name in the output folder
    measure: str
    holds: bool


@dataclass(frozen=True)
class Section:
    """What one figure group made: its PNG file names and the claims it measured."""

    figures: tuple[str, ...]
    claims: tuple[Claim, ...]
