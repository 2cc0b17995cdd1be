"""The discrete PD controllers of eq. (8), C(s) = K (T_d s + 1), run at the loop period T.

One controller per axis. Each tick:

    D[k] = a D[k-1] + (1 - a) (r_ref[k] - r[k])      a = T_f / (T_f + T)
    u[k] = K e[k] + K T_d D[k] + u_ff[k]
    u[k] <- clip(u[k], -limit, +limit), then clip(u[k], u[k-1] - R T, u[k-1] + R T)

e is the error (reference minus measurement), r the measured rate of the regulated output
(velocity for x and y, climb rate, yaw rate) and r_ref the reference's own rate, a designed
signal (the path velocity) rather than the derivative of the set-point. The derivative
therefore acts on the measurement: a new set-point (a new waypoint, a re-plan) moves only
the proportional term and does not kick. When no measured rate is available it is the
backward difference (y[k] - y[k-1]) / T of the measurement, which makes D the classic filtered
derivative T_d s / (T_f s + 1) of -y discretised by backward Euler (Åström & Hägglund,
"Advanced PID Control", 2006, sec. 3.3 and 13.3); backward Euler keeps the filter stable and
free of ringing for every T_f >= 0.

u_ff is an optional feed-forward (the follower's path velocity divided by the plant gain).
The output is saturated to [-limit, limit] (limit <= 1, the range of `Command`) and then
rate-limited to R per second, so a jump in the pose or the path changes a command by at most
R T per tick. There is no integral action, hence no windup to guard against.

A non-finite input (or an intermediate that overflows to NaN) gives a zero command and
restarts the derivative: never a NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.config import require


@dataclass(frozen=True, slots=True)
class PdGains:
    """One axis's PD controller. The unit of `gain` is command per unit of the error.

    For x and y the error is in metres, for altitude in metres, for yaw in radians.
    """

    gain: float
    derivative_time_s: float = 0.0
    derivative_filter_s: float = 0.02
    output_limit: float = 1.0
    rate_limit_per_s: float = 2.0

    def __post_init__(self) -> None:
        require(self.gain >= 0, "gain", "must not be negative")
        require(self.derivative_time_s >= 0, "derivative_time_s", "must not be negative")
        require(self.derivative_filter_s >= 0, "derivative_filter_s", "must not be negative")
        require(0 < self.output_limit <= 1, "output_limit", "must be in (0, 1]")
        require(self.rate_limit_per_s > 0, "rate_limit_per_s", "must be positive")


class DiscretePd:
    """The PD of eq. (8) with filtered derivative, saturation and rate limit, at period dt_s."""

    def __init__(self, gains: PdGains, dt_s: float) -> None:
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        self.gains = gains
        self.dt_s = dt_s
        self._filter_pole = gains.derivative_filter_s / (gains.derivative_filter_s + dt_s)
        self._max_step = gains.rate_limit_per_s * dt_s
        self._derivative = 0.0
        self._last_measurement: float | None = None
        self._command = 0.0

    @property
    def command(self) -> float:
        """The last command returned (0 before the first update)."""
        return self._command

    def reset(self, command: float = 0.0) -> None:
        """Forget the derivative history; the rate limit starts from `command`."""
        self._derivative = 0.0
        self._last_measurement = None
        limit = self.gains.output_limit
        self._command = min(max(command, -limit), limit) if math.isfinite(command) else 0.0

    def update(
        self,
        error: float,
        *,
        measurement: float | None = None,
        measured_rate: float | None = None,
        reference_rate: float = 0.0,
        feedforward: float = 0.0,
    ) -> float:
        """One tick: the command in [-output_limit, output_limit], finite, rate-limited.

        Give `measured_rate` when the rate is measured (velocity telemetry); otherwise the
        rate is differentiated from successive `measurement`s (zero on the first tick).
        """
        finite = math.isfinite
        if not (finite(error) and finite(reference_rate) and finite(feedforward)
                and (measurement is None or finite(measurement))
                and (measured_rate is None or finite(measured_rate))):
            self.reset()
            return 0.0
        rate = self._measured_rate(measurement, measured_rate)
        pole = self._filter_pole
        self._derivative = pole * self._derivative + (1.0 - pole) * (reference_rate - rate)
        g = self.gains
        raw = g.gain * (error + g.derivative_time_s * self._derivative) + feedforward
        if math.isnan(raw) or not math.isfinite(self._derivative):
            self.reset()
            return 0.0
        saturated = min(max(raw, -g.output_limit), g.output_limit)
        last = self._command
        self._command = min(max(saturated, last - self._max_step), last + self._max_step)
        return self._command

    def _measured_rate(self, measurement: float | None, measured_rate: float | None) -> float:
        if measured_rate is not None:
            return measured_rate
        if measurement is None:
            return 0.0
        previous, self._last_measurement = self._last_measurement, measurement
        return 0.0 if previous is None else (measurement - previous) / self.dt_s
