"""Nearest-rank percentiles and the loop's own figures."""

from __future__ import annotations

import math

from groundstation.runtime.tick_stats import TickStats, percentile


def test_nearest_rank_percentile() -> None:
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 50) == 50.0
    assert percentile(values, 99) == 99.0
    assert percentile(values, 100) == 100.0
    assert percentile(values, 0) == 1.0
    assert percentile([7.0], 99) == 7.0
    assert math.isnan(percentile([], 50))


def test_tick_stats_keep_every_tick_in_order() -> None:
    stats = TickStats()
    assert stats.figures().latency_ms_p99 is None
    for compute_ms in (5.0, 1.0, 3.0, 2.0, 4.0):
        stats.add(compute_ms, None, overruns=0)
    stats.add(90.0, 40.0, overruns=1)
    stats.add(1.5, math.nan, overruns=0)  # a latency that is not a number is not counted
    figures = stats.figures()
    assert (figures.count, figures.overruns) == (7, 1)
    assert figures.compute_ms_p50 == 3.0 and figures.compute_ms_p99 == 90.0
    assert figures.latency_ms_p99 == 40.0
