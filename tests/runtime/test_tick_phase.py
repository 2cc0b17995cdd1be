"""The tick phase-locked to the camera (`[runtime] tick = "camera"`), in lockstep flights
through the real runtime, loopback link and emulator (camera 30 Hz, tick 15 Hz):

- ticks started out of phase with the camera move onto it: each tick runs as its frame
  arrives, while the fixed grid (`tick = "deadline"`, the old loop) keeps every fix waiting
  ~30 ms for its tick, exactly one period apart;
- frames hidden for 1.5 s: the fallback keeps the plain 15 Hz grid, and the lock returns
  with the frames;
- under the bursty soak's loss and jitter, no interval is shorter than T - slew (the PD
  assumes T) or longer than T + grace, and the drone neither collides nor leaves the room;
- in real time (`groundstation fly`), the worker thread reads about one frame a period of
  the 30 Hz camera (the others are counted), each tick runs as its fix is ready, at 15 Hz;
- two identical lockstep flights fly the same trajectory.
"""

from __future__ import annotations

import itertools
import statistics
from pathlib import Path
from typing import Any, Self

import pytest

from groundstation.cli import main
from groundstation.runtime.flight_log import read_flight_log
from sim_bridge.inprocess_link import LockstepEmulator
from tests.runtime.faults import Fault, SpoiledLink
from tests.runtime.lockstep import Flown, fly_lockstep
from tests.runtime.test_lossy_mission import PROFILES, Figures, impaired

PERIOD_S = 1.0 / 15.0
CAMERA = {"tick": "camera"}  # not the default yet (docs/runtime.md)
OFFSET_S = 0.03  # the ground station starts this far into a frame period


class LateLink(SpoiledLink):
    """The emulator's link, connected `OFFSET_S` of virtual time late, so that the first
    tick is out of phase with the camera."""

    def __init__(self, emulator: LockstepEmulator) -> None:
        super().__init__(emulator.link)
        self.clock = emulator.clock

    async def __aenter__(self) -> Self:
        await self.clock.sleep_until(self.clock.now_s() + OFFSET_S)
        return await super().__aenter__()


def follow_ticks_of(ticks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [t for t in ticks if t["phase"] == "follow"]


def follow_ticks(flown: Flown) -> list[dict[str, Any]]:
    return follow_ticks_of(flown.ticks())


def fix_ages_s(ticks: list[dict[str, Any]]) -> list[float]:
    """How old each tick's newest fix was when the tick started."""
    return [t["t_s"] - t["fixes"][-1]["capture_t_s"] for t in ticks if t["fixes"]
            and t["fixes"][-1] is not None]


def gaps_s(ticks: list[dict[str, Any]]) -> list[float]:
    return [b["t_s"] - a["t_s"] for a, b in itertools.pairwise(ticks)]


@pytest.mark.realtime
async def test_ticks_move_onto_the_camera_phase_the_deadline_grid_does_not(
        tmp_path: Path) -> None:
    camera = await fly_lockstep(tmp_path, runtime={"tick": "camera"}, wrap_link=LateLink)
    grid = await fly_lockstep(tmp_path, runtime={"tick": "deadline"}, wrap_link=LateLink)
    for flown in (camera, grid):
        assert flown.mission.outcome == "reached"
    camera_ages, grid_ages = fix_ages_s(follow_ticks(camera)), fix_ages_s(follow_ticks(grid))
    assert max(camera_ages) < 0.005  # the frame's own exposure-to-send time only
    assert min(grid_ages) > 0.025  # the old loop: a fix waits for the next grid tick
    assert all(abs(g - PERIOD_S) < 1e-6 for g in gaps_s(grid.ticks()))
    assert abs(statistics.median(gaps_s(follow_ticks(camera))) - PERIOD_S) < 1e-6
    for flown in (camera, grid):  # lateness counts from each tick's own due time
        assert all(t["timing"]["lateness_ms"] < 1e-6 for t in flown.ticks())
        assert not any(t["timing"]["overrun"] or t["timing"]["skipped"] for t in flown.ticks())


@pytest.mark.realtime
async def test_frames_hidden_keep_a_15_hz_grid_and_the_lock_returns(tmp_path: Path) -> None:
    hidden = Fault(after_s=1.0, duration_s=1.5)
    spoiled: list[SpoiledLink] = []

    def wrap(emulator: LockstepEmulator) -> SpoiledLink:
        spoiled.append(SpoiledLink(emulator.link, hide_frames=hidden))
        return spoiled[0]

    flown = await fly_lockstep(tmp_path, runtime=CAMERA, wrap_link=wrap, on_tick=hidden.watch)
    assert spoiled[0].frames_hidden > 40 and hidden.start_t_s is not None
    start, end = hidden.start_t_s, hidden.start_t_s + 1.5
    dark = [t for t in flown.ticks() if start + 0.2 <= t["t_s"] < end]
    assert len(dark) >= 18 and not any(t["fixes"] for t in dark)
    assert all(abs(g - PERIOD_S) < 1e-6 for g in gaps_s(dark))
    after = [t for t in follow_ticks(flown) if t["t_s"] >= end + 1.0]
    # locked again: a fix at most `early` before the tick's floor is taken there, plus the
    # frame's own exposure-to-send time
    assert after and max(fix_ages_s(after)) < flown.setup.runtime.tick_early_s + 0.005
    assert flown.mission.outcome == "reached"


@pytest.mark.realtime
async def test_bursts_of_loss_keep_every_interval_near_a_period(tmp_path: Path) -> None:
    """Seed 3 of the bursty soak: a tick re-anchored on an older fix once came half a period
    after the last, and the PD, fed that as a whole period, flew into a wall (4 collisions)."""
    flown = await fly_lockstep(tmp_path, seed=3, runtime=CAMERA,
                               wrap_link=impaired(PROFILES["bursty"]))
    gaps, runtime = gaps_s(flown.ticks()), flown.setup.runtime
    assert min(gaps) > PERIOD_S - runtime.tick_slew_s - 1e-9
    assert max(gaps) < PERIOD_S + runtime.tick_grace_s + 1e-9
    assert sum(g > PERIOD_S + 1e-6 for g in gaps) > 20  # the jitter did move ticks
    figures = Figures.of(flown)
    assert figures.collisions == 0 and not any("geofence" in f for f in figures.failsafes)


@pytest.mark.realtime
def test_the_worker_reads_one_frame_a_period_of_a_faster_camera(tmp_path: Path) -> None:
    """Real time, real sockets (`groundstation fly`): the worker thread's fixes set the
    ticks."""
    out, config = tmp_path / "rt", tmp_path / "camera.toml"
    config.write_text('[runtime]\ntick = "camera"\n')
    assert main(["fly", "--json", "--no-zenoh", "--config", str(config), "--out", str(out)]) == 0
    records = list(read_flight_log(out / "flight.jsonl"))
    end = next(r for r in records if r["kind"] == "end")
    counters, ticks = end["counters"], [r for r in records if r["kind"] == "tick"]
    assert records[0]["localization"] == "thread" and end["outcome"] == "reached"
    # 30 Hz frames: about one a period is read, the one between is counted and left
    assert counters["frames_not_located"] > 0.35 * counters["frames_received"]
    assert abs(counters["fixes_received"] - len(ticks)) < 0.1 * len(ticks)
    assert abs(len(ticks) / (ticks[-1]["t_s"] - ticks[0]["t_s"]) - 15.0) < 1.0
    # each tick runs as its fix is ready (its lateness counts from then), most at once
    lateness_ms = sorted(t["timing"]["lateness_ms"] for t in follow_ticks_of(ticks))
    assert lateness_ms[len(lateness_ms) // 2] < 2.0


@pytest.mark.realtime
async def test_one_lockstep_flight_twice_is_the_same_flight(tmp_path: Path) -> None:
    first = await fly_lockstep(tmp_path, seed=5, runtime=CAMERA, wrap_link=LateLink)
    second = await fly_lockstep(tmp_path, seed=5, runtime=CAMERA, wrap_link=LateLink)
    assert first.emulator.sim.trajectory() == second.emulator.sim.trajectory()
    assert [t["t_s"] for t in first.ticks()] == [t["t_s"] for t in second.ticks()]
    assert [t["command"] for t in first.ticks()] == [t["command"] for t in second.ticks()]

