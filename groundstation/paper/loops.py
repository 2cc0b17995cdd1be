"""Eq. (8): the x and altitude loops as FRTool shows them, from `groundstation tune`.

The Bode plot (continuous with the exact dead time, and the loop sampled at 15 Hz), the
margins and the closed-loop steps are `tune`'s own figure and JSON, so they cannot drift
from what `tune` reports; the dead time includes the latency measured in the flown mission
(`tune --latency-ms`, the flight's `latency_ms_p99`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from groundstation.paper.claims import Claim, Section
from groundstation.paper.subcommand import run_json

FIGURE = "eq8_loops.png"
PAPER_AXES = ("x", "altitude")  # the loops eq. (8) designs (y is x's twin)


def loops(out: Path, latency_ms: float) -> tuple[Section, dict[str, Any]]:
    """The section, and `tune`'s figures of each axis (margins, crossover, step) with the
    measured `latency_ms` in the loop."""
    figures: dict[str, Any] = run_json("tune", "--json", "--png", str(out / FIGURE),
                                       "--latency-ms", f"{latency_ms:.3f}")
    claims = []
    for axis in PAPER_AXES:
        f = figures[axis]
        gm = f["gain_margin"]
        stable = f["phase_margin_deg"] > 0 and (gm is None or gm > 1)
        gm_text = "inf" if gm is None else f"{f['gain_margin_db']:.1f} dB"
        claims.append(Claim(
            f"eq8_{axis}_stable", f"the PD of eq. (8) keeps the {axis} loop stable at 15 Hz "
            f"with the dead time and the measured latency ({latency_ms:.1f} ms)", FIGURE,
            f"PM {f['phase_margin_deg']:.1f} deg, GM {gm_text}, overshoot "
            f"{f['overshoot_pct']:.1f} %, settling {f['settling_time_s']:.2f} s", stable))
    margins = {a: figures[a] for a in PAPER_AXES}
    return Section((FIGURE,), tuple(claims)), {"latency_ms": latency_ms, **margins}
