"""The discrete PD of eq. (8): hand-worked ticks, no derivative kick, limits, NaN."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.config import FieldError
from groundstation.control.pd import DiscretePd, PdGains

DT = 1.0 / 15.0
PAPER_X = PdGains(gain=0.45, derivative_time_s=1.64, derivative_filter_s=0.02)


def test_two_ticks_by_hand() -> None:
    # a = T_f / (T_f + T) = 0.02 / (0.02 + 1/15) = 3/13.
    # Tick 1: D = (10/13)(0 - 0.2) = -2/13;          u = 0.45 (0.1 + 1.64 D) = -0.06853846
    # Tick 2: D = (3/13)(-2/13) + (10/13)(-0.2) = -32/169;  u = 0.45 (0.1 + 1.64 D) = -0.09473964
    pd = DiscretePd(PAPER_X, DT)
    assert pd.update(0.1, measured_rate=0.2) == pytest.approx(-0.06853846, abs=1e-8)
    assert pd.update(0.1, measured_rate=0.2) == pytest.approx(-0.09473964, abs=1e-8)


def test_a_new_set_point_moves_only_the_proportional_term() -> None:
    pd = DiscretePd(PAPER_X, DT)
    for _ in range(20):
        pd.update(0.0, measured_rate=0.0)
    # A new waypoint 0.2 m away: K e = 0.09, and no derivative of the set-point.
    assert pd.update(0.2, measured_rate=0.0) == pytest.approx(0.09, abs=1e-12)
    assert pd.update(0.2, measured_rate=0.0) == pytest.approx(0.09, abs=1e-12)


def test_reference_rate_and_feedforward_enter_as_designed() -> None:
    unfiltered = PdGains(gain=0.45, derivative_time_s=1.64, derivative_filter_s=0.0,
                         rate_limit_per_s=100.0)
    pd = DiscretePd(unfiltered, DT)
    # No filter: D = r_ref - r = 0.3 - 0.1; u = 0.45 (0 + 1.64 * 0.2) + 0.04 = 0.1876.
    assert pd.update(0.0, measured_rate=0.1, reference_rate=0.3, feedforward=0.04) == (
        pytest.approx(0.1876, abs=1e-12)
    )


def test_differencing_the_measurement_equals_the_measured_rate() -> None:
    by_rate, by_difference = DiscretePd(PAPER_X, DT), DiscretePd(PAPER_X, DT)
    by_difference.update(0.0, measurement=1.0)  # first sample: no rate yet
    by_rate.update(0.0, measured_rate=0.0)
    for k in range(1, 10):
        position = 1.0 + 0.3 * k * DT  # moving at 0.3 m/s
        a = by_rate.update(0.05, measured_rate=0.3)
        b = by_difference.update(0.05, measurement=position)
        assert b == pytest.approx(a, abs=1e-12)


def test_saturation_and_rate_limit() -> None:
    pd = DiscretePd(PdGains(gain=4.0, rate_limit_per_s=2.0), DT)
    outputs = [pd.update(10.0) for _ in range(10)]
    step = 2.0 * DT
    assert outputs[:7] == pytest.approx([step * (k + 1) for k in range(7)])
    assert outputs[7:] == [1.0, 1.0, 1.0]
    assert pd.update(-10.0) == pytest.approx(1.0 - step)
    limited = DiscretePd(PdGains(gain=4.0, output_limit=0.5, rate_limit_per_s=100.0), DT)
    assert limited.update(10.0) == 0.5
    assert limited.update(-10.0) == -0.5


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["error", "measurement", "measured_rate", "reference_rate",
                                   "feedforward"])
def test_a_non_finite_input_gives_a_zero_command(bad: float, where: str) -> None:
    pd = DiscretePd(PdGains(gain=4.0, rate_limit_per_s=100.0), DT)
    assert pd.update(0.2, measurement=0.0) == pytest.approx(0.8)
    inputs: dict[str, float] = {"measurement": 0.0}
    inputs[where] = bad
    error = inputs.pop("error", 0.2)
    assert pd.update(error, **inputs) == 0.0
    assert pd.command == 0.0
    assert pd.update(0.2, measurement=0.0) == pytest.approx(0.8)  # recovers on the next tick


def test_gains_are_checked() -> None:
    with pytest.raises(FieldError, match="gain"):
        PdGains(gain=-1.0)
    with pytest.raises(FieldError, match="output_limit"):
        PdGains(gain=1.0, output_limit=1.5)
    with pytest.raises(FieldError, match="rate_limit_per_s"):
        PdGains(gain=1.0, rate_limit_per_s=0.0)
    with pytest.raises(ValueError, match="dt_s"):
        DiscretePd(PAPER_X, 0.0)


_ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
_TICK = st.tuples(_ANY_FLOAT, st.one_of(st.none(), _ANY_FLOAT), st.one_of(st.none(), _ANY_FLOAT),
                  _ANY_FLOAT, _ANY_FLOAT)


@settings(max_examples=300, deadline=None)
@given(
    gain=st.floats(0.0, 1e6),
    derivative_time_s=st.floats(0.0, 100.0),
    derivative_filter_s=st.floats(0.0, 10.0),
    output_limit=st.floats(1e-3, 1.0),
    rate_limit_per_s=st.floats(1e-3, 1e3),
    ticks=st.lists(_TICK, min_size=1, max_size=30),
)
def test_always_a_finite_command_within_limits(
    gain: float,
    derivative_time_s: float,
    derivative_filter_s: float,
    output_limit: float,
    rate_limit_per_s: float,
    ticks: list[tuple[float, float | None, float | None, float, float]],
) -> None:
    gains = PdGains(gain, derivative_time_s, derivative_filter_s, output_limit, rate_limit_per_s)
    pd = DiscretePd(gains, DT)
    previous = 0.0
    for error, measurement, measured_rate, reference_rate, feedforward in ticks:
        u = pd.update(error, measurement=measurement, measured_rate=measured_rate,
                      reference_rate=reference_rate, feedforward=feedforward)
        assert math.isfinite(u)
        assert abs(u) <= output_limit
        inputs = [error, reference_rate, feedforward, measurement, measured_rate]
        if all(v is None or math.isfinite(v) for v in inputs) and u != 0.0:
            assert abs(u - previous) <= rate_limit_per_s * DT * (1 + 1e-12)
        elif not all(v is None or math.isfinite(v) for v in inputs):
            assert u == 0.0
        previous = u
