"""The reliability plan's rules end to end, in lockstep: each fault is injected one second
into the `follow` phase and must end in the documented action at its time, logged.

- tiles hidden 1.5 s (frames dropped by a link wrapper): HOLD at 0.2 s, HOVER at 1 s,
  resume after 5 good fixes in a row, goal reached; hidden for good: LAND at 5 s;
- NaN fixes 1.5 s (from the localization): dropped and counted; HOLD, HOVER, resume;
- telemetry NaN / Inf 1.5 s: dropped and counted; STALE (HOLD) at 0.1 s, HOVER at 1 s, resume;
- telemetry cut (the loopback downlink loses everything): STALE, HOVER at 1 s, LAND at 5 s;
- commands cut (the uplink loses everything): no progress, NO_PATH; the vehicle's own
  failsafe lands it;
- planner stuck (an unsolvable room): NO_PATH at once, a position hold, LAND after 10 s;
- a localization bias out of the room (fixes shifted 3 m): geofence HOVER at once, LAND
  0.5 s later.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from groundstation.flight.safety import SafetyParams
from groundstation.link.loopback import Impairment
from groundstation.runtime.flight_loop import Localize, TickView
from sim_bridge.inprocess_link import LockstepEmulator
from tests.runtime.faults import Fault, SpoiledLink, spoiled_fixes
from tests.runtime.lockstep import Flown, fly_lockstep
from tests.support.paths import CONFIGS

# The rules are judged once a tick: a reaction may come up to one whole tick (and a float's
# rounding) after its time.
TICK_S = 1 / 15 + 1e-9


def delay(flown: Flown, fault: Fault, contains: str) -> float:
    """Seconds from the fault's start to the first failsafe event containing `contains`."""
    assert fault.start_t_s is not None, "the fault never started"
    return flown.first_event("failsafe", contains, after_s=fault.start_t_s) - fault.start_t_s


def commands_between(flown: Flown, start_s: float, end_s: float) -> list[list[float]]:
    return [t["command"] for t in flown.ticks()
            if start_s <= t["t_s"] < end_s and t["command"] is not None]


def assert_never_nan(flown: Flown) -> None:
    for tick in flown.ticks():
        assert tick["command"] is None or all(v is not None and math.isfinite(v)
                                              for v in tick["command"])


@pytest.mark.realtime
async def test_hidden_tiles_hold_then_hover_then_resume(tmp_path: Path) -> None:
    fault = Fault(duration_s=1.5)
    flown = await fly_lockstep(
        tmp_path, wrap_link=lambda emu: SpoiledLink(emu.link, hide_frames=fault),
        on_tick=fault.watch)
    assert delay(flown, fault, "hold: localization_stale") == pytest.approx(0.2, abs=TICK_S)
    hover = delay(flown, fault, "hover: localization_lost")
    assert hover == pytest.approx(1.0, abs=TICK_S)
    resumed = delay(flown, fault, "resumed")
    assert 1.5 + 4 * TICK_S - 1e-6 <= resumed <= 1.5 + 7 * TICK_S  # five good fixes in a row
    start = fault.start_t_s
    assert start is not None
    assert all(c == [0.0, 0.0, 0.0, 0.0]
               for c in commands_between(flown, start + hover, start + resumed))
    assert flown.mission.outcome == "reached"
    assert flown.emulator.sim.score()["collisions"] == 0


async def test_tiles_hidden_for_good_land_at_five_seconds(tmp_path: Path) -> None:
    fault = Fault()
    flown = await fly_lockstep(
        tmp_path, wrap_link=lambda emu: SpoiledLink(emu.link, hide_frames=fault),
        on_tick=fault.watch)
    assert delay(flown, fault, "land: localization_lost") == pytest.approx(5.0, abs=TICK_S)
    assert flown.mission.outcome == "failsafe_localization_lost"
    sim = flown.emulator.sim
    assert sim.phase.value == "landed" and sim.score()["collisions"] == 0
    end = next(r for r in flown.records if r["kind"] == "end")
    assert (end["outcome"], end["phase"]) == ("failsafe_localization_lost", "landed")


@pytest.mark.realtime
async def test_nan_fixes_are_dropped_and_counted(tmp_path: Path) -> None:
    fault = Fault(duration_s=1.5)

    def wrap(localize: Localize, emu: LockstepEmulator) -> Localize:
        del emu
        return spoiled_fixes(localize, fault)

    flown = await fly_lockstep(tmp_path, wrap_localize=wrap, on_tick=fault.watch)
    assert flown.mission.counters.fixes_rejected >= 20
    assert delay(flown, fault, "hold: localization_stale") == pytest.approx(0.2, abs=TICK_S)
    assert delay(flown, fault, "hover: localization_lost") == pytest.approx(1.0, abs=TICK_S)
    assert delay(flown, fault, "resumed") > 1.5
    assert_never_nan(flown)
    assert flown.mission.outcome == "reached"


@pytest.mark.realtime
async def test_nan_telemetry_is_dropped_and_counted(tmp_path: Path) -> None:
    fault = Fault(duration_s=1.5)
    link: list[SpoiledLink] = []

    def wrap(emu: LockstepEmulator) -> SpoiledLink:
        link.append(SpoiledLink(emu.link, nan_telemetry=fault))
        return link[0]

    flown = await fly_lockstep(tmp_path, wrap_link=wrap, on_tick=fault.watch)
    assert flown.mission.counters.telemetry_rejected == link[0].telemetry_spoiled >= 40
    # STALE after three telemetry periods (0.1 s at 30 Hz), seen at the next tick.
    assert delay(flown, fault, "hold: telemetry_stale") == pytest.approx(0.1, abs=TICK_S)
    assert delay(flown, fault, "hover: telemetry_lost") == pytest.approx(1.0, abs=TICK_S)
    assert delay(flown, fault, "resumed") == pytest.approx(1.5, abs=TICK_S)
    assert_never_nan(flown)
    assert flown.mission.outcome == "reached"


async def test_telemetry_cut_stale_then_hover_then_land(tmp_path: Path) -> None:
    fault = Fault()

    def cut(view: TickView, emu: LockstepEmulator) -> None:
        opened = fault.start_s is None
        fault.watch(view, emu)
        if opened and fault.start_s is not None:
            emu.link.downlink.impairment = Impairment(loss=1.0)

    flown = await fly_lockstep(tmp_path, on_tick=cut, mission={"land_timeout_s": 8.0})
    assert delay(flown, fault, "hold: telemetry_stale") == pytest.approx(0.1, abs=TICK_S)
    assert delay(flown, fault, "hover: ") == pytest.approx(1.0, abs=TICK_S)
    assert delay(flown, fault, "land: ") == pytest.approx(5.0, abs=TICK_S)
    land = next(e for e in flown.events("failsafe") if e["message"].startswith("land: "))
    assert "telemetry_lost" in land["details"]["reasons"]
    assert flown.first_event("link", "link lost") > (fault.start_t_s or 0.0) + 3.5
    # The land request still reached the vehicle; only its confirmation was lost.
    sim = flown.emulator.sim
    assert sim.phase.value == "landed" and sim.score()["collisions"] == 0
    assert any("landing not confirmed" in e["message"] for e in flown.events("failsafe"))


async def test_commands_cut_no_progress_and_the_vehicle_lands_itself(tmp_path: Path) -> None:
    # Two seconds in: past the first re-plans around sensed obstacles (each starts a new
    # progress window), which the room-to-stop speed near obstacles brings later.
    fault = Fault(after_s=2.0)

    def cut(view: TickView, emu: LockstepEmulator) -> None:
        opened = fault.start_s is None
        fault.watch(view, emu)
        if opened and fault.start_s is not None:
            emu.link.uplink.impairment = Impairment(loss=1.0)

    # A vehicle deaf to its commands also parts from its model (flight/health.py), which
    # would hover first: off here, so that this is the no-progress rule alone.
    flown = await fly_lockstep(tmp_path, on_tick=cut,
                               runtime={"safety": SafetyParams(model_check=False)})
    assert 2.0 <= delay(flown, fault, "NO_PATH: no progress") <= 5.0
    sim = flown.emulator.sim
    assert sim.failsafes["gcs_lost"] == 1 and sim.phase.value == "landed"
    assert flown.mission.outcome == "vehicle_failsafe"
    assert delay(flown, fault, "the vehicle is landing by itself") == pytest.approx(
        5.0, abs=2 * TICK_S)


async def test_an_unsolvable_goal_hovers_with_no_path_then_lands(tmp_path: Path) -> None:
    flown = await fly_lockstep(tmp_path, CONFIGS / "unsolvable.toml")
    no_path = flown.first_event("failsafe", "NO_PATH: no_path")
    landing = flown.first_event("phase", "landing (no_path)")
    assert landing - no_path == pytest.approx(10.0, abs=TICK_S)
    assert flown.mission.outcome == "no_path" and not flown.mission.reached
    # A position hold: never the last motion command repeated, the drone stays put.
    held = commands_between(flown, no_path + 2.0, landing)
    assert held and max(abs(c[0]) + abs(c[1]) for c in held) < 0.05
    truth = [r for r in flown.records if r["kind"] == "truth" and no_path <= r["t_s"] < landing]
    xs, ys = [r["x_m"] for r in truth], [r["y_m"] for r in truth]
    assert max(xs) - min(xs) < 0.05 and max(ys) - min(ys) < 0.05
    assert flown.emulator.sim.phase.value == "landed"


async def test_a_localization_bias_out_of_the_room_hovers_then_lands(tmp_path: Path) -> None:
    fault = Fault()

    def wrap(localize: Localize, emu: LockstepEmulator) -> Localize:
        del emu
        return spoiled_fixes(localize, fault, shift_x_m=3.0)

    flown = await fly_lockstep(tmp_path, wrap_localize=wrap, on_tick=fault.watch)
    hover = delay(flown, fault, "hover: geofence_breach")
    assert hover <= 4 * TICK_S
    assert delay(flown, fault, "land: geofence_breach") - hover == pytest.approx(0.5,
                                                                                 abs=TICK_S)
    assert flown.mission.outcome == "failsafe_geofence_breach"
    score = flown.emulator.sim.score()
    assert score["collisions"] == 0 and flown.emulator.sim.phase.value == "landed"
