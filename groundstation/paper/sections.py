"""Every figure group in the paper's order, then the report."""

from __future__ import annotations

from pathlib import Path

from groundstation.control.compensation import CompensationParams
from groundstation.control.plant import PlantParams
from groundstation.paper.claims import Claim, Section
from groundstation.paper.compensation_field import compensation_field
from groundstation.paper.emulator_response import emulator_response
from groundstation.paper.flown_mission import flown_mission
from groundstation.paper.loops import loops
from groundstation.paper.planning_rooms import fig6, fig7, fig9, fig10
from groundstation.paper.plant_steps import plant_steps
from groundstation.paper.report import write_report

FIG9_ROOMS = ("fig9a_complex", "fig9b_complex")
# The paper's eq. (7) parameters, n = 4 and L0 = 0.5 m (also the project's defaults).
PAPER_COMPENSATION = CompensationParams(threshold_m=0.5, exponent=4.0)


def regenerate(out: Path, *, quick: bool) -> tuple[Path, list[Claim]]:
    """Draw every figure into `out` and write the report; the report's path and the claims."""
    flight_sections, flight = flown_mission(out)
    loop_section, margins = loops(out, flight["latency_ms_p99"])
    plant = PlantParams()
    sections: list[Section] = [
        plant_steps(out, plant),
        emulator_response(out, plant),
        loop_section,
        fig6(out),
        fig7(out),
        fig9(out, FIG9_ROOMS[:1] if quick else FIG9_ROOMS),
        fig10(out),
        compensation_field(out, PAPER_COMPENSATION, 12 if quick else 21),
        *flight_sections,
    ]
    claims = [c for s in sections for c in s.claims]
    figures = [f for s in sections for f in s.figures]
    extra = {"figures": figures, "margins": margins, "flight": flight}
    return write_report(out, claims, figures, extra), claims
