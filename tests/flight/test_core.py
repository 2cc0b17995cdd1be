"""The pure mission, tick by tick with inputs written by hand: the phases, the operator's
commands, bad data counted. (Whole flights against the emulator are in tests/flight.)"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from groundstation.control.params import ControlParams
from groundstation.control.plant import PlantParams
from groundstation.errors import ConfigError
from groundstation.flight.core import FlightCore
from groundstation.flight.moving import PeerObservation
from groundstation.flight.params import MissionParams
from groundstation.flight.tick_io import ActionResult, FixReport, Phase, TickInputs, TickOutput
from groundstation.localization.fix import Fix
from groundstation.runtime.params import RuntimeParams
from groundstation.runtime.setup import load_setup
from groundstation.scenario import Scenario, load_scenario
from groundstation.types import (
    Command,
    FlightState,
    OperatorAbort,
    OperatorCommand,
    OperatorGoal,
    OperatorKill,
    OperatorLand,
    Telemetry,
)
from tests.support.paths import CONFIGS

TICK_S = 1 / 15


def scenario() -> Scenario:
    return load_scenario(CONFIGS / "fig14_room.toml")


def mission(**changes: Any) -> FlightCore:
    params = RuntimeParams(mission=replace(MissionParams(), **changes))
    room = scenario()
    return FlightCore(room, params, ControlParams(), PlantParams(), room.planner, start_s=100.0)


def sample(t_s: float, *, altitude_m: float = 0.0, state: FlightState = FlightState.LANDED,
           battery_pct: float | None = 90.0, vx: float = 0.0) -> Telemetry:
    return Telemetry(time_s=t_s, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0,
                     altitude_m=altitude_m, vx_body_mps=vx, vy_body_mps=0.0, vz_mps=0.0,
                     battery_pct=battery_pct, armed=state is not FlightState.LANDED,
                     flight_state=state)


def fix_at(t_s: float, x_m: float = 0.5, y_m: float = 0.5) -> FixReport:
    return FixReport(t_s, 0, Fix(x_m, y_m, 0.0, 1.2, 0.9, ((1, 1),)), 1.0)


def step(m: FlightCore, t_s: float, *, flying: bool, frames: int = 10, fix: bool = True,
         commands: tuple[OperatorCommand, ...] = (),
         actions: tuple[ActionResult, ...] = ()) -> TickOutput:
    state = FlightState.FLYING if flying else FlightState.LANDED
    telemetry = [sample(t_s, altitude_m=1.2 if flying else 0.0, state=state)]
    return m.step(TickInputs(now_s=t_s, telemetry=telemetry,
                             fixes=[fix_at(t_s)] if fix else [], commands=commands,
                             actions=actions, frames_received=frames))


def airborne(m: FlightCore) -> float:
    """Checks, take-off, altitude: returns the time of the first FOLLOW tick."""
    out = step(m, 100.0, flying=False)
    assert out.request == "takeoff" and m.phase is Phase.TAKEOFF and out.command is None
    out = step(m, 100.0 + TICK_S, flying=False)
    assert out.command is not None and not any(vars_of(out.command))  # HOVER, taking off
    out = step(m, 100.0 + 2 * TICK_S, flying=True, actions=(ActionResult("takeoff", True),))
    assert phase_of(m) is Phase.FOLLOW and out.path_changed
    return 100.0 + 2 * TICK_S


def phase_of(m: FlightCore) -> Phase:
    """Read through a function: mypy would keep `m.phase` narrowed across `step`."""
    return m.phase


def vars_of(command: Command) -> tuple[float, ...]:
    return (command.forward, command.left, command.up, command.yaw_ccw)


def test_checks_wait_for_telemetry_and_frames_then_take_off() -> None:
    m = mission()
    out = m.step(TickInputs(now_s=100.0, frames_received=0))
    assert (m.phase, out.request, out.command) == (Phase.CHECKS, None, None)
    out = step(m, 100.1, flying=False, frames=0)
    assert m.phase is Phase.CHECKS  # telemetry but no camera yet
    out = step(m, 100.2, flying=False, frames=1)
    assert (m.phase, out.request) == (Phase.TAKEOFF, "takeoff")
    assert [e.kind for e in out.events] == ["phase"]


def test_a_low_battery_fails_the_checks_at_their_timeout() -> None:
    m = mission(checks_timeout_s=1.0)
    for k in range(20):
        t = 100.0 + k * TICK_S
        out = m.step(TickInputs(now_s=t, telemetry=[sample(t, battery_pct=12.0)],
                                frames_received=5))
        assert out.request is None
    assert m.done and m.outcome == "checks_failed" and m.phase is Phase.LANDED
    assert m.takeoff_s is None


def test_a_refused_take_off_lands_and_says_why() -> None:
    m = mission()
    step(m, 100.0, flying=False)
    out = step(m, 100.1, flying=False, actions=(ActionResult("takeoff", False, "denied"),))
    assert out.request == "land"  # in case it is in the air after all ...
    assert any("denied" in e.message for e in out.events)
    # ... but the vehicle says it is on the ground: the mission is over.
    assert out.done and (m.phase, m.outcome) == (Phase.LANDED, "takeoff_failed")


def test_the_first_plan_starts_where_the_drone_is_and_ends_on_the_goal() -> None:
    m = mission()
    airborne(m)
    path = m.navigator.path
    assert path is not None and path.revision == 1 and path.reason == "plan"
    assert path.waypoints[0] == pytest.approx((0.5, 0.5))
    assert path.waypoints[-1] == m.scenario.mission.goal


def test_operator_goals_are_checked_then_flown() -> None:
    m = mission()
    t = airborne(m)
    assert "outside the room" in (m.goal_problem(OperatorGoal("drone1", 5.0, 1.0)) or "")
    assert "safety margin" in (m.goal_problem(OperatorGoal("drone1", 2.6, 0.6)) or "")
    out = step(m, t + TICK_S, flying=True, commands=(OperatorGoal("drone1", 2.0, 2.5, "op"),))
    path = m.navigator.path
    assert path is not None and (path.revision, path.reason) == (2, "goal")
    assert path.waypoints[-1] == (2.0, 2.5) and out.path_changed
    assert any(e.kind == "command" and e.details["request_id"] == "op" for e in out.events)


def test_a_drone_no_nearer_its_goal_gives_up_on_it_until_a_new_goal() -> None:
    """Held where it is (here: every fix at the start) for `stuck_after_s`: NO_PATH, no
    re-plan brings it back (the failsafe's recovery neither), it lands unless the operator
    sends a new goal, which it then flies."""
    m = mission(stuck_after_s=1.0, no_path_land_after_s=3.0)
    t = follow_s = airborne(m)
    events = []
    while phase_of(m) is Phase.FOLLOW and t < 102.0:
        t += TICK_S
        events += step(m, t, flying=True).events
    assert phase_of(m) is Phase.NO_PATH and 1.0 <= t - follow_s <= 1.0 + 2.5 * TICK_S
    assert any("no 0.3 m nearer (3, 3) in 1 s" in e.message for e in events)
    revision = m.navigator.path.revision if m.navigator.path else 0
    m._plan(t, "recover")  # what a failsafe's recovery asks for
    assert phase_of(m) is Phase.NO_PATH and m.navigator.path is not None
    assert m.navigator.path.revision == revision
    out = step(m, t + TICK_S, flying=True, commands=(OperatorGoal("drone1", 2.0, 2.5, "op"),))
    assert phase_of(m) is Phase.FOLLOW and out.path_changed
    t += TICK_S
    while phase_of(m) is not Phase.LANDING and t < 110.0:
        t += TICK_S
        step(m, t, flying=True)
    assert phase_of(m) is Phase.LANDING  # stuck again on the new goal, then NO_PATH's 3 s


def test_land_and_abort_from_the_operator() -> None:
    m = mission()
    t = airborne(m)
    out = step(m, t + TICK_S, flying=True, commands=(OperatorLand("drone1"),))
    assert (m.phase, out.request, m.outcome) == (Phase.LANDING, "land", "operator_land")
    assert m.goal_problem(OperatorGoal("drone1", 2.0, 2.0)) is not None  # no goals now

    m = mission(abort_hover_s=1.0)
    t = airborne(m)
    step(m, t + TICK_S, flying=True, commands=(OperatorAbort("drone1"),))
    assert m.phase is Phase.ABORT
    requests = [step(m, t + k * TICK_S, flying=True).request for k in range(2, 20)]
    assert requests.count("land") == 1 and requests.index("land") == 14  # after 1 s
    assert m.outcome == "aborted"


def test_abort_holds_and_lands_and_only_a_kill_stops_the_motors() -> None:
    """R14: an abort is "stop moving now" (before, it stopped the motors in the air by
    default); the flight termination is the operator's separate, confirmed kill."""
    m = mission()
    t = airborne(m)
    out = step(m, t + TICK_S, flying=True, commands=(OperatorAbort("drone1"),))
    assert (m.phase, out.request) == (Phase.ABORT, None)
    assert out.command is not None and math.hypot(out.command.forward, out.command.left) < 0.2
    requests = [step(m, t + k * TICK_S, flying=True).request for k in range(2, 60)]
    assert "emergency" not in requests and requests.count("land") == 1

    m = mission()
    t = airborne(m)
    out = step(m, t + TICK_S, flying=True, commands=(OperatorKill("drone1", "k1"),))
    assert (m.phase, out.request, m.outcome) == (Phase.LANDING, "emergency", "killed")
    assert any(e.kind == "command" and e.details["request_id"] == "k1" for e in out.events)
    m.step(TickInputs(now_s=t + 2 * TICK_S, actions=[ActionResult("emergency", True)]))
    assert m.phase is Phase.LANDED and m.outcome == "killed"


def test_non_finite_telemetry_and_fixes_are_dropped_and_counted() -> None:
    m = mission()
    t = airborne(m)
    bad = replace(sample(t + TICK_S, altitude_m=math.nan, state=FlightState.FLYING))
    nan_fix = FixReport(t + TICK_S, 1, Fix(math.nan, 0.5, 0.0, 1.2, 0.9, ((1, 1),)), 1.0)
    out = m.step(TickInputs(now_s=t + TICK_S, telemetry=[bad], fixes=[nan_fix, fix_at(t)],
                            frames_received=20))
    assert m.counters.telemetry_rejected == 1 and m.counters.fixes_rejected == 1
    assert out.command is not None and out.command.is_finite()
    assert m.telemetry is not None and math.isfinite(m.telemetry.altitude_m)


def test_a_vehicle_that_lands_by_itself_ends_the_mission() -> None:
    m = mission()
    t = airborne(m)
    landing = sample(t + TICK_S, altitude_m=0.8, state=FlightState.LANDING)
    m.step(TickInputs(now_s=t + TICK_S, telemetry=[landing], fixes=[fix_at(t + TICK_S)],
                      frames_received=20))
    assert (m.phase, m.outcome) == (Phase.LANDING, "vehicle_failsafe")
    out = step(m, t + 2 * TICK_S, flying=False)
    assert out.done and m.phase is Phase.LANDED


def test_the_traffic_table_sets_the_predictions_each_snapshot_hands_out(tmp_path: Path) -> None:
    """A scenario's `[runtime.traffic]` reaches the core: a peer heard on the bus is handed
    out with its prediction over that horizon, at that step, for the bus's `moving` key."""
    path = tmp_path / "room.toml"
    path.write_text((CONFIGS / "fig14_room.toml").read_text()
                    + "\n[runtime.traffic]\nhorizon_s = 1.0\nstep_s = 0.5\n")
    setup = load_setup(path)
    assert (setup.runtime.traffic.horizon_s, setup.runtime.traffic.step_s) == (1.0, 0.5)
    core = FlightCore(setup.scenario, setup.runtime, ControlParams(), PlantParams(),
                      setup.scenario.planner, start_s=100.0)
    peer = PeerObservation("bravo", 100.0, "follow", 2.0, 1.0, 0.3, 0.0, 0.25, 0.05)
    out = core.step(TickInputs(now_s=100.0, telemetry=[sample(100.0)], fixes=[fix_at(100.0)],
                               frames_received=10, peers=[peer]))
    (tracked,) = out.snapshot.moving
    assert tracked.obstacle.key == "peer:bravo"
    assert [ahead_s for ahead_s, *_ in tracked.track] == [0.0, 0.5, 1.0]
    assert [round(x_m, 6) for _, x_m, _, _ in tracked.track] == [2.0, 2.15, 2.3]


def test_bad_traffic_settings_are_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "room.toml"
    path.write_text((CONFIGS / "fig14_room.toml").read_text()
                    + "\n[runtime.traffic]\nhorizon_s = -1.0\n")
    with pytest.raises(ConfigError, match=r"\[runtime\.traffic\] horizon_s: must be positive"):
        load_setup(path)
