"""Finding 8 of issue 11 (the tick half): a plan is asked for in the core's output and
answered in a later tick's inputs, the drone holding its position meanwhile (or, for a
re-plan around a sensed obstacle, flying on while the old path is clear for
`replan_lead_m` ahead), so the planner never runs on the tick. The core stays pure: the
same answers give the same flight."""

from __future__ import annotations

from dataclasses import replace

import pytest

from groundstation.control.params import ControlParams
from groundstation.control.plant import PlantParams
from groundstation.flight.core import FlightCore
from groundstation.flight.navigator import PlanAnswer, PlanRequest, design
from groundstation.flight.params import MissionParams
from groundstation.flight.tick_io import ActionResult, Phase, TickInputs, TickOutput
from groundstation.runtime.params import RuntimeParams
from groundstation.types import FlightState, OperatorGoal, RangeReading
from tests.flight.test_core import TICK_S, fix_at, phase_of, sample, scenario, step


def beside(**mission: float) -> FlightCore:
    room = scenario()
    params = RuntimeParams(mission=replace(MissionParams(), **mission))
    return FlightCore(room, params, ControlParams(), PlantParams(), room.planner,
                      start_s=100.0, plan_beside=True)


def tick(m: FlightCore, t_s: float, *answers: PlanAnswer,
         goal: OperatorGoal | None = None, ranges: tuple[RangeReading, ...] = (),
         at: tuple[float, float] = (0.5, 0.5)) -> TickOutput:
    return m.step(TickInputs(now_s=t_s, telemetry=[sample(t_s, altitude_m=1.2,
                                                          state=FlightState.FLYING)],
                             fixes=[fix_at(t_s, *at)], frames_received=10, plans=answers,
                             commands=(goal,) if goal else (), ranges=ranges))


def following(m: FlightCore) -> float:
    """Take off and fly the first plan; the time of the next tick."""
    step(m, 100.0, flying=False)
    step(m, 100.0 + TICK_S, flying=False)
    asked = step(m, 100.0 + 2 * TICK_S, flying=True,
                 actions=(ActionResult("takeoff", True),)).plan
    assert asked is not None
    tick(m, 100.0 + 3 * TICK_S, design(asked))
    assert phase_of(m) is Phase.FOLLOW
    return 100.0 + 4 * TICK_S


def sweep_of_the_box(t_s: float) -> RangeReading:
    """fig14_room's unknown box, 1.6 m on along the diagonal from the start (heading 0)."""
    return RangeReading(time_s=t_s, bearings_rad=(0.785398,), distances_m=(1.6,),
                        clear_bearings_rad=(), min_range_m=0.05, max_range_m=2.0,
                        sector_width_rad=0.1)


def asked_to_replan(m: FlightCore, t_s: float) -> tuple[PlanRequest, float]:
    """Sweeps of the box until the map holds it and a re-plan is asked for; the request
    and the next tick's time."""
    for _ in range(10):
        out = tick(m, t_s, ranges=(sweep_of_the_box(t_s),))
        t_s += TICK_S
        if out.plan is not None:
            return out.plan, t_s
    raise AssertionError("no re-plan asked for")


@pytest.mark.parametrize(("lead_m", "flies_on"), [(0.5, True), (3.0, False)])
def test_a_re_plan_flies_on_along_the_old_path_while_it_is_clear_ahead(
        lead_m: float, flies_on: bool) -> None:
    m = beside(replan_lead_m=lead_m)
    t = following(m)
    old = m.follower.path if m.follower is not None else None
    asked, t = asked_to_replan(m, t)
    assert asked.reason == "replan" and m.follower is not None
    assert (m.follower.path is old) is flies_on  # else held where it is (one waypoint)
    assert len(m.follower.path.waypoints) > 1 or not flies_on
    out = tick(m, t, design(asked))
    assert out.path_changed and out.snapshot.path is not None
    assert out.snapshot.path.reason == "replan" and phase_of(m) is Phase.FOLLOW


def test_the_plan_is_asked_for_held_for_and_flown_when_answered() -> None:
    m = beside()
    step(m, 100.0, flying=False)
    step(m, 100.0 + TICK_S, flying=False)
    out = step(m, 100.0 + 2 * TICK_S, flying=True, actions=(ActionResult("takeoff", True),))
    asked = out.plan
    assert asked is not None and asked.reason == "plan" and not out.path_changed
    assert phase_of(m) is Phase.ALTITUDE and m.navigator.path is None
    t = 100.0 + 3 * TICK_S
    out = tick(m, t)  # not answered yet: still holding, nothing asked again
    assert out.plan is None and phase_of(m) is Phase.ALTITUDE
    answer = design(asked)
    out = tick(m, t + TICK_S, answer)
    assert out.path_changed and phase_of(m) is Phase.FOLLOW
    assert out.snapshot.path is not None and out.snapshot.path.revision == 1
    assert not tick(m, t + 2 * TICK_S, answer).path_changed  # answered once only


def test_a_newer_request_makes_the_older_answer_stale() -> None:
    m = beside()
    step(m, 100.0, flying=False)
    step(m, 100.0 + TICK_S, flying=False)
    first = step(m, 100.0 + 2 * TICK_S, flying=True,
                 actions=(ActionResult("takeoff", True),)).plan
    assert first is not None
    t = 100.0 + 3 * TICK_S
    tick(m, t, design(first))
    assert phase_of(m) is Phase.FOLLOW
    second = tick(m, t + TICK_S, goal=OperatorGoal("drone1", 2.0, 2.5)).plan
    third = tick(m, t + 2 * TICK_S, goal=OperatorGoal("drone1", 3.0, 3.0)).plan
    assert second is not None and third is not None and third.number > second.number
    assert not tick(m, t + 3 * TICK_S, design(second)).path_changed  # superseded
    out = tick(m, t + 4 * TICK_S, design(third))
    assert out.path_changed and out.snapshot.path is not None
    assert out.snapshot.path.goal == (3.0, 3.0) and out.snapshot.path.reason == "goal"


def test_flying_on_holds_where_the_clear_lead_is_used_up_before_the_answer() -> None:
    m = beside(replan_lead_m=0.5)
    asked, t = asked_to_replan(m, following(m))
    assert m.follower is not None and len(m.follower.path.waypoints) > 1
    held_at = None
    for k in range(1, 30):  # along the diagonal towards the box, the plan still designed
        x = 0.5 + 0.03 * k
        tick(m, t, at=(x, x))
        t += TICK_S
        if len(m.follower.path.waypoints) == 1:
            held_at = x
            break
    assert held_at is not None and held_at < 1.3  # 0.5 m before the box's safety region
    assert m.navigator.free(held_at, held_at)
    out = tick(m, t, design(asked), at=(held_at, held_at))
    assert out.path_changed and phase_of(m) is Phase.FOLLOW
