"""The control loop's own figures: compute time per tick, latency, overruns.

`percentile` is the nearest-rank percentile (the smallest value with at least q % of the
values at or below it), used both live (`TickStats`, published at 15 Hz) and in the flight
summary, so the two never disagree.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

from groundstation.bus.schema import TickFigures


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """Nearest-rank percentile `q` (0..100) of ascending `sorted_values`; NaN when empty."""
    if not sorted_values:
        return math.nan
    rank = max(1, math.ceil(q / 100.0 * len(sorted_values)))
    return float(sorted_values[min(rank, len(sorted_values)) - 1])


class TickStats:
    """Figures over the flight so far, kept sorted so a percentile costs nothing."""

    def __init__(self) -> None:
        self.count = 0
        self.overruns = 0
        self._compute_ms: list[float] = []
        self._latency_ms: list[float] = []

    def add(self, compute_ms: float, latency_ms: float | None, *, overruns: int) -> None:
        """One tick: its compute time, the latency of the fix it used (if a new one), and
        how many deadlines were missed before or by it."""
        self.count += 1
        self.overruns += overruns
        bisect.insort(self._compute_ms, compute_ms)
        if latency_ms is not None and math.isfinite(latency_ms):
            bisect.insort(self._latency_ms, latency_ms)

    def figures(self) -> TickFigures:
        latency = percentile(self._latency_ms, 99)
        return TickFigures(
            count=self.count,
            overruns=self.overruns,
            compute_ms_p50=percentile(self._compute_ms, 50),
            compute_ms_p99=percentile(self._compute_ms, 99),
            latency_ms_p99=latency if math.isfinite(latency) else None,
        )
