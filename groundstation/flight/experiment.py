"""An identification experiment as the flight core flies it: `Experiment`, a hold point and
per axis a signal added to the hold loop's command, one value a control tick.

The core (`FlightCore(..., experiment=...)`) flies it in place of a planned path: after the
altitude phase it holds `hold_xy_m` (the FOLLOW phase, on a path of one point) and, after
`settle_s`, plays each axis's signal on top of the hold command, `settle_s` of hold between
axes and after the last, then lands (`experiment_done`). The safety supervisor watches it as
it watches any mission. Each axis's start and end is an `excitation` event, which is how
`groundstation experiment` cuts the flight log into the excitation log.
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.config import require
from groundstation.control.plant import AXES, Axis


@dataclass(frozen=True, slots=True)
class AxisSignal:
    """The normalized command added on `axis`, one value per control tick."""

    axis: Axis
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        require(self.axis in AXES, "axis", f"must be one of {', '.join(AXES)}")
        require(bool(self.values), "values", "must not be empty")
        require(all(abs(v) <= 1 for v in self.values), "values", "must be within [-1, 1]")


@dataclass(frozen=True, slots=True)
class Experiment:
    hold_xy_m: tuple[float, float]  # where the drone is held [m]
    signals: tuple[AxisSignal, ...]
    period_s: float  # one value of a signal per this (the control tick)
    settle_s: float = 3.0  # hold before each axis and after the last [s]

    def __post_init__(self) -> None:
        require(bool(self.signals), "signals", "must name at least one axis")
        require(self.period_s > 0, "period_s", "must be positive")
        require(self.settle_s >= 0, "settle_s", "must not be negative")

    def at(self, elapsed_s: float) -> tuple[int, float] | None:
        """(axis index, value) `elapsed_s` after the experiment began: the index of the
        signal under way, or -1 (value 0) while holding between axes; None once it is over."""
        t = elapsed_s
        for index, signal in enumerate(self.signals):
            t -= self.settle_s
            if t < 0:
                return -1, 0.0
            sample = int(t / self.period_s + 1e-6)
            if sample < len(signal.values):
                return index, signal.values[sample]
            t -= len(signal.values) * self.period_s
        return (-1, 0.0) if t < self.settle_s else None

    @property
    def duration_s(self) -> float:
        return sum(self.settle_s + len(s.values) * self.period_s
                   for s in self.signals) + self.settle_s
