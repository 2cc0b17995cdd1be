"""The excitation signals: levels, period, band and seeds."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.identification.excitation import multisine, prbs, steps


@pytest.mark.parametrize("order", [5, 6, 7, 8, 9, 10, 11])
def test_prbs_is_maximum_length(order: int) -> None:
    period = 2**order - 1
    signal = prbs(2 * period, 1, 0.1, seed=3, order=order)
    assert set(np.unique(signal)) == {-0.1, 0.1}
    assert np.array_equal(signal[:period], signal[period:])  # the period is 2^n - 1 ...
    assert np.sum(signal[:period] > 0) == 2 ** (order - 1)  # ... with one more high than low
    # ... and its autocorrelation is flat: -1/period at every lag but 0.
    circular = [float(np.dot(signal[:period], np.roll(signal[:period], lag))) / 0.01
                for lag in range(1, period)]
    assert np.allclose(circular, -1.0)


def test_prbs_holds_each_bit_and_the_seed_shifts_it() -> None:
    held = prbs(100, 4, 0.2, seed=1, order=7)
    assert np.array_equal(held, np.repeat(prbs(25, 1, 0.2, seed=1, order=7), 4))
    assert not np.array_equal(prbs(100, 1, 0.2, seed=1), prbs(100, 1, 0.2, seed=2))
    assert np.array_equal(prbs(100, 1, 0.2, seed=1), prbs(100, 1, 0.2, seed=1))


def test_multisine_has_its_band_only() -> None:
    samples, period = 600, 1.0 / 15.0
    signal = multisine(samples, period, (0.1, 1.5), 0.1, seed=4)
    assert np.max(np.abs(signal)) == pytest.approx(0.1)
    power = np.abs(np.fft.rfft(signal)) ** 2
    frequency = np.fft.rfftfreq(samples, period)
    inside = (frequency >= 0.1) & (frequency <= 1.5)
    assert power[~inside].sum() < 1e-20 * power[inside].sum()
    assert np.all(power[inside] > 0.5 * power[inside].mean())  # every harmonic is there


def test_steps_is_a_staircase() -> None:
    assert steps(10, 2, 0.3).tolist() == [0.0, 0.0, 0.3, 0.3, 0.0, 0.0, -0.3, -0.3, 0.0, 0.0]


@pytest.mark.parametrize("call", [
    lambda: prbs(10, 0, 0.1, 1), lambda: prbs(10, 1, 1.5, 1), lambda: prbs(10, 1, 0.1, 1, 4),
    lambda: multisine(100, 0.1, (6.0, 8.0), 0.1, 1), lambda: steps(0, 1, 0.1),
])
def test_bad_arguments_are_refused(call: object) -> None:
    with pytest.raises(ValueError):
        call()  # type: ignore[operator]
