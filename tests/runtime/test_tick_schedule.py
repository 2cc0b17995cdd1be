"""The camera-locked schedule alone (runtime/tick_schedule.py), on a virtual clock whose
every wake-up comes `WAKE_LATE_S` late, as a real event loop's does. Results come exactly
one period apart, out of phase with the first tick: the tick moves onto them and stays
there (it used to slide behind them by the wake-up's delay each tick, until each tick
waited for the result after next: a saw-tooth of fix ages up to a period), and every
interval stays within the slew and the grace of a period."""

from __future__ import annotations

import asyncio
import itertools

import pytest

from groundstation.runtime.tick_schedule import CameraSchedule

PERIOD_S = 1.0 / 15.0
EARLY_S, SLEW_S, GRACE_S = 0.015, 0.003, 0.005
WAKE_LATE_S = 0.0006  # a wake-up's own delay on a busy event loop
FIRST_RESULT_S = 0.030  # the results' phase: 30 ms after the first tick


class LateClock:
    """Virtual time; delivers the results due before each deadline to the schedule, and
    wakes every sleeper `WAKE_LATE_S` past its deadline."""

    def __init__(self, results_s: list[float]) -> None:
        self.t_s = 0.0
        self.results_s = results_s
        self.ready_at_s: list[float] = []
        self.schedule: CameraSchedule | None = None

    def now_s(self) -> float:
        return self.t_s

    async def sleep_until(self, deadline_s: float) -> None:
        assert self.schedule is not None
        while self.results_s and self.results_s[0] <= deadline_s:
            ready_s = self.results_s.pop(0)
            self.t_s = max(self.t_s, ready_s)
            self.ready_at_s.append(ready_s)
            self.schedule.ready(self.t_s)
            self.t_s += WAKE_LATE_S  # the tick it wakes starts this late
            await asyncio.sleep(0)  # the waiting tick runs (and cancels this sleeper)
        self.t_s = max(self.t_s, deadline_s + WAKE_LATE_S)


async def _ticks(count: int, results_s: list[float]) -> tuple[list[float], list[float]]:
    """Each tick's start and the age of the newest result ready by then."""
    clock = LateClock(results_s)
    schedule = CameraSchedule(clock, PERIOD_S, early_s=EARLY_S, slew_s=SLEW_S,
                              grace_s=GRACE_S)
    clock.schedule = schedule
    starts, ages = [], []
    for _ in range(count):
        await schedule.next_tick()
        starts.append(clock.now_s())
        ready = [r for r in clock.ready_at_s if r <= clock.now_s()]
        ages.append(clock.now_s() - ready[-1] if ready else float("inf"))
    return starts, ages


async def test_the_tick_moves_onto_results_a_period_apart_and_stays_there() -> None:
    results = [FIRST_RESULT_S + k * PERIOD_S for k in range(400)]
    starts, ages = await _ticks(300, results)
    settled = ages[30:]  # the slew moves the tick at most 3 ms a tick: 30 ms in 10
    assert max(settled) < WAKE_LATE_S + 1e-9
    gaps = [b - a for a, b in itertools.pairwise(starts)]
    assert min(gaps) > PERIOD_S - SLEW_S - WAKE_LATE_S - 1e-9
    assert max(gaps) < PERIOD_S + GRACE_S + WAKE_LATE_S + 1e-9
    assert sum(gaps[30:]) / len(gaps[30:]) == pytest.approx(PERIOD_S, abs=1e-6)


async def test_without_results_the_ticks_keep_the_plain_grid() -> None:
    starts, _ = await _ticks(100, [])
    # a wake-up's delay does not add up: tick k > 0 starts WAKE_LATE_S past k periods
    assert starts[-1] - starts[1] == pytest.approx(98 * PERIOD_S, abs=1e-9)
