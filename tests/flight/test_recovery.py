"""Finding 5 of issue 11, tick by tick: after a gap in every input (a frozen emulator) the
core hovers, then holds where the drone is and re-plans from there; it never flies on the
path or the command from before the gap."""

from __future__ import annotations

from groundstation.flight.tick_io import Phase, TickInputs
from groundstation.types import HOVER
from tests.flight.test_core import TICK_S, airborne, mission, phase_of, step

GAP_S = 3.0


def test_after_a_gap_the_core_holds_then_plans_from_where_the_drone_is() -> None:
    m = mission()
    t = airborne(m)
    first = m.navigator.path
    assert first is not None
    for _ in range(15):  # a second along the path
        t += TICK_S
        step(m, t, flying=True)
    gap_end = t + GAP_S
    hovered = []
    while t < gap_end:  # nothing arrives: no telemetry, no frames
        t += TICK_S
        out = m.step(TickInputs(now_s=t, frames_received=10))
        if t - (gap_end - GAP_S) >= 1.0 + TICK_S:
            hovered.append(out.command)
    assert hovered and all(c == HOVER for c in hovered)
    recovered = None
    for _ in range(30):
        t += TICK_S
        out = step(m, t, flying=True)
        if out.path_changed:
            recovered = out
            break
        # Until the decision: zero sticks, never the old path's command.
        assert out.command == HOVER
    assert recovered is not None and recovered.snapshot.path is not None
    path = recovered.snapshot.path
    assert path.reason == "recover" and path.revision == first.revision + 1
    assert any("recovered: holding the current pose" in e.message for e in recovered.events)
    assert phase_of(m) is Phase.FOLLOW
    assert not any(e.message.startswith("NO_PATH") for e in recovered.events)
