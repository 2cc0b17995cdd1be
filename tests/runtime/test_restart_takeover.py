"""R10's restart half: a ground station started against a vehicle already in the air (one
restarted after a `kill -9`) takes it over only with fresh telemetry and a fresh tile fix,
holding where the drone is and planning from there; otherwise it lands it; it never flies
anything from before (docs/runtime.md, "Found in the air").

The rule tick by tick on the pure core, then with real processes: `python -m sim_bridge`
flying, its ground station killed with SIGKILL along the path, a new `groundstation fly`
started 1 s and 10 s later, and one restarted unable to read the tiles. The emulator is its own
`generic` vehicle (an ArduPilot or PX4 personality lands on stick silence at once), with its
land-on-silence failsafe put off to 15 s, so that each restart finds the drone in the air;
one found landing by itself is followed down (the tick-by-tick test).
"""

from __future__ import annotations

import math
import os
import signal
import time
from pathlib import Path
from typing import Any

import pytest

from groundstation.flight.tick_io import FixReport, Phase, TickInputs
from groundstation.runtime.flight_log import read_flight_log
from groundstation.scenario import load_scenario
from groundstation.types import FlightState
from tests.flight.test_core import TICK_S, fix_at, mission, phase_of, sample, vars_of
from tests.runtime.processes import end_all, final_score, start_emulator, start_fly
from tests.support.paths import CONFIGS

SCENARIO = CONFIGS / "fig14_room.toml"
HERE = (2.0, 1.2)  # where the drone was found, away from the mission's start (0.5, 0.5)


def found(t_s: float, state: FlightState = FlightState.FLYING, *,
          fixes: list[FixReport] | None = None) -> TickInputs:
    return TickInputs(now_s=t_s, telemetry=[sample(t_s, altitude_m=1.2, state=state)],
                      fixes=fixes or [], frames_received=10)


def test_found_in_the_air_it_hovers_until_a_fresh_fix_then_plans_from_there() -> None:
    m = mission()
    t = 100.0
    for _ in range(5):  # telemetry but no tile fix yet: hover, nothing else
        out = m.step(found(t))
        assert out.request is None  # no take-off
        assert out.command is not None and not any(vars_of(out.command))
        assert m.phase is Phase.CHECKS
        t += TICK_S
    out = m.step(found(t, fixes=[fix_at(t, *HERE)]))
    taken = next(e for e in out.events if e.kind == "phase")
    assert taken.details == {"phase": "altitude", "x_m": HERE[0], "y_m": HERE[1]}
    assert m.supervisor is not None and m.takeoff_s == t
    for _ in range(3):
        t += TICK_S
        m.step(found(t, fixes=[fix_at(t, *HERE)]))
    assert phase_of(m) is Phase.FOLLOW
    path = m.navigator.path
    assert path is not None and path.waypoints[0] == pytest.approx(HERE)  # from here
    assert path.waypoints[-1] == m.scenario.mission.goal


def test_found_in_the_air_without_a_fix_it_lands_after_5_s() -> None:
    m = mission()
    t = 100.0
    requests = []
    while t < 100.0 + 6.0:
        out = m.step(found(t))
        assert out.command is not None and not any(vars_of(out.command))  # hover only
        requests.append(out.request)
        t += TICK_S
    assert [r for r in requests if r] == ["land"]
    assert (m.phase, m.outcome) == (Phase.LANDING, "takeover_no_fix")
    land_t = 100.0 + TICK_S * requests.index("land")
    assert land_t - 100.0 == pytest.approx(m.params.safety.fix_land_after_s, abs=TICK_S)


def test_found_landing_by_itself_it_is_followed_down() -> None:
    m = mission()
    out = m.step(found(100.0, FlightState.LANDING))
    assert out.request == "land" and (m.phase, m.outcome) == (Phase.LANDING, "vehicle_failsafe")


def test_without_telemetry_nothing_is_decided() -> None:
    m = mission()
    out = m.step(TickInputs(now_s=100.0, telemetry=[], frames_received=10))
    assert (m.phase, out.request, out.command) == (Phase.CHECKS, None, None)


# ---- real processes -------------------------------------------------------------------


def _room(tmp_path: Path) -> Path:
    """The default room flown by the emulator's own vehicle (`generic`: stick silence for 1 s
    hovers), whose land-on-silence failsafe waits 15 s, not 5 s, so that the drone is still
    in the air when the new ground station comes (a new process takes seconds to start)."""
    path = tmp_path / "room.toml"
    path.write_text(SCENARIO.read_text() + '\n[sim.mavlink]\nautopilot = "generic"\n'
                    "[sim.failsafe]\nheartbeat_timeout_s = 15.0\n")
    return path


def _ticks_and_events(out: Path) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    records = list(read_flight_log(out / "flight.jsonl"))
    return ([r for r in records if r["kind"] == "tick"],
            [r for r in records if r["kind"] == "event"])


def _restart(tmp_path: Path, scenario: Path, restart_after_s: float, *options: str,
             ) -> tuple[dict[str, Any], Path]:
    """Fly, kill -9 the ground station 5 s into the path, start a new one (with `options`)
    after `restart_after_s`; the emulator's score and the new flight's folder."""
    sim, gcs = start_emulator(scenario, seed=1)
    first = second = None
    again = tmp_path / "restarted"
    try:
        first = start_fly(gcs, scenario, tmp_path / "first")
        first.wait_for_line("follow", 40.0)
        time.sleep(5.0)
        os.kill(first.proc.pid, signal.SIGKILL)
        assert first.finish(10.0) == -signal.SIGKILL
        time.sleep(restart_after_s)
        second = start_fly(gcs, scenario, again, *options)
        second.finish(120.0)
        assert sim.finish(60.0) == 0, "".join(sim.stderr)[-3000:]
    finally:
        end_all(first, second, sim)
    return final_score(sim), again


@pytest.mark.realtime
@pytest.mark.parametrize("restart_after_s", [1.0, 10.0])
def test_a_restarted_ground_station_takes_the_drone_over_from_where_it_is(
        tmp_path: Path, restart_after_s: float) -> None:
    score, out = _restart(tmp_path, _room(tmp_path), restart_after_s)
    ticks, events = _ticks_and_events(out)
    phases = [e["details"]["phase"] for e in events if e["event"] == "phase"]
    print(f"restart after {restart_after_s:g} s: phases {phases}; emulator: reached "
          f"{score['reached_goal']}, collisions {score['collisions']}")
    assert phases[0] == "altitude" and "takeoff" not in phases  # taken over, not taken off
    assert all(t["request"] != "takeoff" for t in ticks)
    taken = next(e for e in events if e["event"] == "phase")
    before = [t for t in ticks if t["t_s"] < taken["t_s"] and t["command"] is not None]
    assert all(not any(t["command"]) for t in before)  # hover until a fresh pose
    path = next(r for r in read_flight_log(out / "flight.jsonl") if r["kind"] == "path")
    held = (taken["details"]["x_m"], taken["details"]["y_m"])
    assert path["waypoints"][0] == pytest.approx(list(held), abs=0.05)  # planned from there
    start = load_scenario(SCENARIO).mission.start
    assert math.dist(held, start) > 0.3  # the drone was away from the old mission's start
    assert score["reached_goal"] and score["collisions"] == 0 and not score["crashed"]
    assert score["phase"] == "landed"


@pytest.mark.realtime
def test_restarted_unable_to_read_the_tiles_it_lands_the_drone(tmp_path: Path) -> None:
    blind = tmp_path / "blind.toml"  # no tile has this much contrast: never a fix
    blind.write_text("[localization.detector]\nmin_contrast_grey = 256.0\n")
    score, out = _restart(tmp_path, _room(tmp_path), 1.0, "--config", str(blind))
    ticks, events = _ticks_and_events(out)
    commands = [t["command"] for t in ticks if t["command"] is not None]
    messages = [e["message"] for e in events]
    print(f"restart without a tile fix: events {messages}; emulator: collisions "
          f"{score['collisions']}")
    assert commands and all(not any(c) for c in commands)  # nothing but hover, then land
    assert [t["request"] for t in ticks if t["request"]] == ["land"]
    end = next(r for r in read_flight_log(out / "flight.jsonl") if r["kind"] == "end")
    assert end["outcome"] == "takeover_no_fix"
    assert score["collisions"] == 0 and not score["crashed"] and score["phase"] == "landed"
