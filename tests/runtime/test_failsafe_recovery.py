"""Finding 5 of issue 11: after a failsafe nothing moves the drone but an explicit decision.

Telemetry, frames and ranges frozen for 3 s one second into `follow` (what a `kill -STOP` of
the emulator does to the ground station's inputs): HOLD, then HOVER; once the estimate is
fresh again the drone holds where it is and re-plans from there (path reason `recover`),
never flying the path it had before the gap.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from groundstation.link.loopback import Impairment
from groundstation.runtime.flight_loop import TickView
from sim_bridge.inprocess_link import LockstepEmulator
from tests.runtime.faults import Fault
from tests.runtime.lockstep import fly_lockstep

GAP_S = 3.0


@pytest.mark.realtime
async def test_a_telemetry_gap_ends_in_a_hold_and_a_new_plan(tmp_path: Path) -> None:
    fault = Fault(duration_s=GAP_S)
    cut = Impairment(loss=1.0)

    def freeze(view: TickView, emu: LockstepEmulator) -> None:
        fault.watch(view, emu)
        emu.link.downlink.impairment = cut if fault.active() else Impairment()

    flown = await fly_lockstep(tmp_path, on_tick=freeze)
    assert fault.start_t_s is not None
    resumed_s = fault.start_t_s + GAP_S
    paths = [r for r in flown.records if r["kind"] == "path"]
    before = [p for p in paths if p["t_s"] < fault.start_t_s]
    recovered = [p for p in paths if p["t_s"] >= resumed_s]
    assert before and recovered, [(p["t_s"], p["reason"]) for p in paths]
    new = recovered[0]
    assert new["reason"] == "recover" and new["revision"] == before[-1]["revision"] + 1
    # From the hover on until the new path, no tick flies: a hover, then a position hold.
    held = [t for t in flown.ticks() if fault.start_t_s + 1.1 <= t["t_s"] < new["t_s"]]
    assert held and all(abs(t["command"][0]) + abs(t["command"][1]) < 0.1 for t in held)
    # The new path starts where the drone is, not on the old one.
    truth = min((r for r in flown.records if r["kind"] == "truth"),
                key=lambda r: abs(r["t_s"] - new["t_s"]))
    start = new["waypoints"][0]
    assert math.hypot(start[0] - truth["x_m"], start[1] - truth["y_m"]) < 0.15
    assert not any("no progress" in e["message"] for e in flown.events("failsafe"))
    assert flown.mission.outcome == "reached"
    assert flown.emulator.sim.score()["collisions"] == 0
