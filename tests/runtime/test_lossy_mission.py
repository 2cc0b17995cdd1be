"""R7: the default room flown in lockstep over a bad network, 20 seeds per profile.

The impairment sits on the loopback pair between the ground station and the emulated drone,
on both directions (each its own seeded generator): 20 % loss, 1 % duplicates, and a delay of
25-75 ms each way, so that the control loop sees 50-150 ms from a sample to the command it
brings (the jitter reorders); and a bursty profile (Gilbert-Elliott: bursts of whole-item
loss on top of a light random loss, the same delay). The plan's pass figures, per seed, against
one clean flight of the same room: the mission is reached in at most 1.5 x the clean flight
time, the true path error RMS is at most max(2 x clean, 0.30 m), no failsafe beyond a HOLD
(the STALE mark a late sample earns), no collision, and the drone never goes backwards
along its path (duplicated and reordered commands); at least 19 of 20 seeds pass. Each seed's
figures are printed.
"""

from __future__ import annotations

import asyncio
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from groundstation.control.polyline import Polyline
from groundstation.link.loopback import Impairment, LoopbackParams, loopback_pair
from groundstation.runtime.summary import summarize
from sim_bridge.inprocess_link import LockstepEmulator
from tests.link.test_loopback import send_numbered
from tests.runtime.lockstep import Flown, fly_lockstep

SEEDS = range(1, 21)
PASSING_SEEDS = 19
DELAYS = {"latency_s": 0.025, "jitter_s": 0.05}  # each way: 50-150 ms around the loop
PROFILES = {
    "random": Impairment(loss=0.20, duplicate=0.01, **DELAYS),
    # Bursts of 4 items on average, entered about every 50: about 12 % lost in all.
    "bursty": Impairment(loss=0.05, duplicate=0.01, burst_start=0.02, burst_end=0.25,
                         burst_loss=1.0, **DELAYS),
}
TIME_RATIO_MAX = 1.5
RMS_FLOOR_M = 0.30
BACKWARDS_MAX_M = 0.05  # the true progress along the path may dip this much, no more
QUIET_ACTIONS = ("hold", "none")  # a HOLD and its end are the STALE mark, not a failsafe


@dataclass(frozen=True)
class Figures:
    outcome: str
    flight_s: float
    rms_m: float
    collisions: int
    failsafes: tuple[str, ...]
    backwards_m: float

    @classmethod
    def of(cls, flown: Flown) -> Figures:
        summary = summarize(flown.records, log="", plot=None)
        failsafes = tuple(e["message"] for e in flown.events("failsafe")
                          if e["details"].get("action") not in QUIET_ACTIONS)
        return cls(summary["outcome"], summary["flight_time_s"] or float("inf"),
                   summary["true_path_error_rms_m"] or float("inf"),
                   summary["collisions"], failsafes, backwards_m(flown.records))

    def problems(self, clean: Figures) -> list[str]:
        found = []
        if self.outcome != "reached":
            found.append(f"outcome {self.outcome}")
        if self.flight_s > TIME_RATIO_MAX * clean.flight_s:
            found.append(f"time {self.flight_s / clean.flight_s:.2f} x clean")
        if self.rms_m > max(2 * clean.rms_m, RMS_FLOOR_M):
            found.append(f"RMS {self.rms_m:.3f} m")
        if self.collisions:
            found.append(f"{self.collisions} collision(s)")
        if self.failsafes:
            found.append(f"failsafes {list(self.failsafes[:3])}")
        if self.backwards_m > BACKWARDS_MAX_M:
            found.append(f"went back {self.backwards_m:.3f} m")
        return found

    def line(self, clean: Figures) -> str:
        return (f"{self.outcome:<10} flight {self.flight_s:6.2f} s "
                f"({self.flight_s / clean.flight_s:4.2f} x clean), RMS {self.rms_m:.3f} m, "
                f"collisions {self.collisions}, failsafes {len(self.failsafes)}, "
                f"back {self.backwards_m:.3f} m")


def backwards_m(records: list[dict[str, Any]]) -> float:
    """The largest dip of the drone's true progress along the path in force, below the
    furthest it had come on that path, over the `follow` ticks."""
    ticks = [(r["t_s"], r["phase"]) for r in records if r["kind"] == "tick"]
    paths = [(r["t_s"], Polyline([tuple(p) for p in r["waypoints"]]))
             for r in records if r["kind"] == "path"]
    worst, furthest, current = 0.0, -np.inf, None
    tick = path = -1
    for sample in (r for r in records if r["kind"] == "truth"):
        while tick + 1 < len(ticks) and ticks[tick + 1][0] <= sample["t_s"]:
            tick += 1
        while path + 1 < len(paths) and paths[path + 1][0] <= sample["t_s"]:
            path += 1
        if tick < 0 or path < 0 or ticks[tick][1] != "follow":
            continue
        line = paths[path][1]
        if line is not current:
            current, furthest = line, -np.inf
        arc_m = line.project(np.array([sample["x_m"], sample["y_m"]]), 0.0, line.length_m).arc_m
        furthest = max(furthest, arc_m)
        worst = max(worst, furthest - arc_m)
    return worst


def impaired(impairment: Impairment) -> Any:
    def wrap(emulator: LockstepEmulator) -> Any:
        emulator.link.uplink.impairment = impairment
        emulator.link.downlink.impairment = impairment
        return emulator.link

    return wrap


async def test_bursty_loss_drops_runs_of_items_at_its_rate() -> None:
    bursty = Impairment(burst_start=0.05, burst_end=0.25)  # bad 1/6 of the time, 4 items long
    got = set(await send_numbered(bursty, seed=5, count=6000))
    lost = [i for i in range(6000) if i not in got]
    runs = 1 + sum(1 for a, b in itertools.pairwise(lost) if b != a + 1)
    assert 0.12 < len(lost) / 6000 < 0.21
    assert 3.0 < len(lost) / runs < 5.0  # random loss at that rate: runs of 1.2


async def test_a_lost_request_is_sent_again_until_answered() -> None:
    link, vehicle = loopback_pair(params=LoopbackParams(request_resend_s=0.1))
    vehicle.heartbeat()

    async def answer() -> None:
        while True:
            vehicle.answer(await vehicle.next_request(), accepted=True)

    async with link:
        answering = asyncio.ensure_future(answer())
        link.uplink.impairment = Impairment(loss=1.0)
        asyncio.get_running_loop().call_later(
            0.25, lambda: setattr(link.uplink, "impairment", Impairment()))
        await link.emergency(timeout=2.0)
        answering.cancel()
    assert link.uplink.counters.dropped >= 2 and link.uplink.counters.delivered >= 1


@pytest.mark.realtime  # 21 lockstep flights a profile: about 100 s of one core each
@pytest.mark.parametrize("profile", ["random", "bursty"])
async def test_a_mission_over_a_bad_network_meets_the_plan(tmp_path: Path, profile: str) -> None:
    clean = Figures.of(await fly_lockstep(tmp_path, seed=0))
    print(f"\nR7 {profile}: clean {clean.line(clean)}")
    failing = {}
    for seed in SEEDS:
        figures = Figures.of(await fly_lockstep(tmp_path, seed=seed,
                                                wrap_link=impaired(PROFILES[profile])))
        problems = figures.problems(clean)
        print(f"R7 {profile} seed {seed:2d}: {figures.line(clean)}"
              + (f"  FAIL: {'; '.join(problems)}" if problems else ""))
        if problems:
            failing[seed] = problems
    passed = len(SEEDS) - len(failing)
    print(f"R7 {profile}: {passed} of {len(SEEDS)} seeds pass")
    assert passed >= PASSING_SEEDS, failing
