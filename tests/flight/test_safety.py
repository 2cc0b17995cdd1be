"""Each safety rule of the reliability plan fires at its time, and only then."""

from __future__ import annotations

import math

import pytest

from groundstation.config import build
from groundstation.errors import ConfigError
from groundstation.flight.safety import Action, Geofence, SafetyParams, SafetySupervisor

TICK_S = 1 / 15
FENCE = Geofence(0.1, 3.4, 0.1, 3.4)


def run(supervisor: SafetySupervisor, until_s: float, *, fixes: bool, telemetry: bool = True,
        start_s: float = 0.0, speed_mps: float = 0.3,
        position: tuple[float, float] = (1.0, 1.0)) -> list[tuple[float, Action, tuple[str, ...]]]:
    """Tick from start_s to until_s; returns (time, action, reasons) per tick."""
    out = []
    t = start_s
    while t < until_s - 1e-9:
        t += TICK_S
        if fixes:
            supervisor.observe_fix(t, ok=True)
        if telemetry:
            supervisor.observe_telemetry(t)
        supervisor.observe_progress(t, speed_mps * t)
        verdict = supervisor.assess(t, *position, moving=True)
        out.append((t, verdict.action, verdict.reasons))
    return out


def first_time(trace: list[tuple[float, Action, tuple[str, ...]]], action: Action) -> float:
    return next(t for t, a, _ in trace if a >= action)


def test_healthy_flight_needs_no_action() -> None:
    sup = SafetySupervisor(SafetyParams(), FENCE, start_s=0.0)
    assert all(a is Action.NONE for _, a, _ in run(sup, 10.0, fixes=True))


def test_lost_tiles_hold_then_hover_then_land() -> None:
    sup = SafetySupervisor(SafetyParams(), FENCE, start_s=0.0)
    run(sup, 2.0, fixes=True)
    trace = run(sup, 9.0, fixes=False, start_s=2.0)
    assert first_time(trace, Action.HOLD) == pytest.approx(2.2, abs=TICK_S)
    assert first_time(trace, Action.HOVER) == pytest.approx(3.0, abs=TICK_S)
    assert first_time(trace, Action.LAND) == pytest.approx(7.0, abs=TICK_S)
    assert "localization_lost" in trace[-1][2]
    # LAND is latched even when the tiles come back.
    assert run(sup, 10.0, fixes=True, start_s=9.0)[-1][1] is Action.LAND


def test_resume_after_a_long_loss_needs_five_good_fixes_in_a_row() -> None:
    sup = SafetySupervisor(SafetyParams(), FENCE, start_s=0.0)
    run(sup, 1.0, fixes=True)
    assert run(sup, 2.5, fixes=False, start_s=1.0)[-1][1] is Action.HOVER
    actions = []
    for k in range(1, 8):
        t = 2.5 + k * TICK_S
        sup.observe_fix(t, ok=k != 3)  # a bad frame breaks the first run of good ones
        sup.observe_telemetry(t)
        actions.append(sup.assess(t, 1.0, 1.0, moving=False).action)
    # Good fixes at k = 4, 5, 6, 7, ... the fifth in a row would be k = 8: still hovering.
    assert all(a is Action.HOVER for a in actions)
    t = 2.5 + 8 * TICK_S
    sup.observe_fix(t, ok=True)
    sup.observe_telemetry(t)
    assert sup.assess(t, 1.0, 1.0, moving=False).action is Action.NONE


def test_short_loss_resumes_on_the_first_fix() -> None:
    sup = SafetySupervisor(SafetyParams(), FENCE, start_s=0.0)
    run(sup, 1.0, fixes=True)
    assert run(sup, 1.5, fixes=False, start_s=1.0)[-1][1] is Action.HOLD
    assert run(sup, 1.5 + TICK_S, fixes=True, start_s=1.5)[-1][1] is Action.NONE


def test_stale_telemetry() -> None:
    params = SafetyParams(telemetry_rate_hz=30.0)
    sup = SafetySupervisor(params, FENCE, start_s=0.0)
    run(sup, 1.0, fixes=True)
    trace = run(sup, 7.0, fixes=True, telemetry=False, start_s=1.0)
    assert first_time(trace, Action.HOLD) == pytest.approx(1.1, abs=TICK_S)
    assert "telemetry_stale" in next(r for _, a, r in trace if a is Action.HOLD)
    assert first_time(trace, Action.HOVER) == pytest.approx(2.0, abs=TICK_S)
    assert first_time(trace, Action.LAND) == pytest.approx(6.0, abs=TICK_S)


def test_no_progress_hovers_and_is_not_watched_while_not_moving() -> None:
    sup = SafetySupervisor(SafetyParams(), FENCE, start_s=0.0)
    trace = run(sup, 3.0, fixes=True, speed_mps=0.01)  # 2 cm in 2 s
    # Watched for a whole window from the first progress sample, one tick in.
    assert first_time(trace, Action.HOVER) == pytest.approx(2.0 + TICK_S, abs=TICK_S)
    assert "no_progress" in trace[-1][2]
    assert sup.assess(3.1, 1.0, 1.0, moving=False).action is Action.NONE
    sup.reset_progress()  # a new path: a new window, watched from its first sample
    for t in (3.1, 3.2):
        sup.observe_fix(t, ok=True)
        sup.observe_telemetry(t)
        sup.observe_progress(t, 1.0)
    assert sup.assess(3.2, 1.0, 1.0, moving=True).action is Action.NONE


def test_geofence_breach_hovers_at_once_and_lands_soon() -> None:
    sup = SafetySupervisor(SafetyParams(breach_land_after_s=0.5), FENCE, start_s=0.0)
    run(sup, 1.0, fixes=True)
    trace = run(sup, 2.0, fixes=True, start_s=1.0, position=(3.45, 1.0))
    assert trace[0][1] is Action.HOVER
    assert first_time(trace, Action.LAND) == pytest.approx(1.0 + TICK_S + 0.5, abs=TICK_S)
    assert FENCE.clip(5.0, -1.0) == (3.4, 0.1)


def test_nan_position_counts_as_a_breach() -> None:
    sup = SafetySupervisor(SafetyParams(), FENCE, start_s=0.0)
    sup.observe_fix(0.05, ok=True)
    sup.observe_telemetry(0.05)
    assert sup.assess(0.05, math.nan, 1.0, moving=False).action is Action.HOVER


def test_inconsistent_thresholds_are_rejected() -> None:
    with pytest.raises(ConfigError, match="fix_hold_after_s"):
        build(SafetyParams, {"fix_hover_after_s": 6.0}, source="x.toml", where="runtime.safety")
