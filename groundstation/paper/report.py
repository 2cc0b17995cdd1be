"""The report: one markdown table of the claims, and the same as JSON for scripts."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from groundstation.errors import InputError
from groundstation.paper.claims import Claim

REPORT_NAME, RESULTS_NAME = "report.md", "results.json"


def markdown(claims: Sequence[Claim], figures: Sequence[str]) -> str:
    rows = ["# The paper's evaluation, regenerated", "",
            "| claim | figure | measured | holds |", "|---|---|---|---|"]
    rows += [f"| {c.claim} | [{c.figure}]({c.figure}) | {c.measure} | "
             f"{'yes' if c.holds else '**no**'} |" for c in claims]
    rows += ["", *(f"![{name}]({name})" for name in figures), ""]
    return "\n".join(rows)


def write_report(out: Path, claims: Sequence[Claim], figures: Sequence[str],
                 extra: dict[str, Any]) -> Path:
    """Write report.md and results.json (the claims and `extra`) into `out`."""
    results = {"claims": [asdict(c) for c in claims], **extra}
    try:
        (out / REPORT_NAME).write_text(markdown(claims, figures), encoding="utf-8")
        (out / RESULTS_NAME).write_text(json.dumps(results, indent=2), encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{out}: cannot write the report: {exc.strerror or exc}") from None
    return out / REPORT_NAME
