"""A battery that drains linearly while the motors are armed, with a linear voltage curve."""

from __future__ import annotations

from sim_bridge.config import BatteryParams


class Battery:
    """Charge in percent; voltage interpolated between `empty_v` (0 %) and `full_v` (100 %)."""

    def __init__(self, params: BatteryParams) -> None:
        self._params = params
        self.remaining_pct = params.start_pct

    def step(self, dt_s: float, *, armed: bool) -> None:
        if self._params.enabled and armed:
            drain = self._params.drain_pct_per_min * dt_s / 60.0
            self.remaining_pct = max(0.0, self.remaining_pct - drain)

    @property
    def voltage_v(self) -> float:
        p = self._params
        return p.empty_v + (p.full_v - p.empty_v) * self.remaining_pct / 100.0
