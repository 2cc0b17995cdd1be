"""The benches' one way to time: a callable timed, samples summarised, a cost beside its baseline.

Every bench prints its figures against a baseline measured in the same run, so that load
from elsewhere on the machine falls on both alike; `versus` writes that line. Percentiles are
nearest-rank, `groundstation.runtime.tick_stats.percentile`, the definition the flight
summary uses.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

from groundstation.runtime.tick_stats import percentile

T = TypeVar("T")


def timed(work: Callable[[], T]) -> tuple[T, float]:
    """`work()`'s result and the wall seconds it took."""
    start = time.perf_counter()
    result = work()
    return result, time.perf_counter() - start


def elapsed_s(work: Callable[[], object]) -> float:
    """Wall seconds of one call of `work`."""
    return timed(work)[1]


def per_call_s(work: Callable[[], object], *, calls: int, repeat: int = 1) -> float:
    """Mean seconds of one call over `calls` calls in a row, the best of `repeat` such runs."""

    def run() -> None:
        for _ in range(calls):
            work()

    return min(elapsed_s(run) for _ in range(repeat)) / calls


def median_s(work: Callable[[], object], repeats: int, *, warm: bool = False) -> float:
    """Median wall seconds of `repeats` calls (after one untimed call when `warm`)."""
    if warm:
        work()
    return statistics.median(elapsed_s(work) for _ in range(repeats))


def best_s(works: Sequence[Callable[[], object]], repeats: int) -> list[float]:
    """The fastest of `repeats` timed calls of each of `works`, interleaved call by call."""
    best = [math.inf] * len(works)
    for _ in range(repeats):
        for k, work in enumerate(works):
            best[k] = min(best[k], elapsed_s(work))
    return best


def percentiles(values: Sequence[float], qs: Sequence[float]) -> list[float]:
    """Nearest-rank percentiles `qs` (0..100) of `values`, in the order asked."""
    ordered = sorted(values)
    return [percentile(ordered, q) for q in qs]


def duration(seconds: float) -> str:
    """`seconds` in the unit that keeps 1-3 digits before the point: s, ms or us."""
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us")):
        if abs(seconds) >= scale:
            return f"{seconds / scale:.2f} {unit}"
    return f"{seconds * 1e6:.3f} us"


def versus(label: str, ours_s: float, baseline_label: str, baseline_s: float,
           width: int = 44) -> str:
    """`label  12.34 us = 0.521 x baseline (23.70 us)`: a cost and its ratio to a baseline."""
    return (f"{label:<{width}} {duration(ours_s):>10} = {ours_s / baseline_s:7.3g} x "
            f"{baseline_label} ({duration(baseline_s)})")
