"""Input signals that excite one axis of the plant for identification, seeded and (nearly)
zero-mean, so the drone drifts little while it flies them.

- `prbs`: a maximum-length pseudo-random binary sequence (the paper's choice, after Ljung,
  "System Identification", 2nd ed., ch. 13): a linear-feedback shift register of `order`
  bits, each bit held `hold_samples` samples. Its spectrum is flat up to about
  1 / (2.3 hold T) Hz, so `hold_samples` sets the band; the seed picks the register's start.
- `multisine`: a sum of sines on the record's own frequency grid within a band, random
  phases from the seed (a periodic signal with a chosen spectrum and a low crest factor).
- `steps`: a staircase 0, +a, 0, -a, ... of `hold_samples` each: the plain step test, whose
  gain and time constant are read at a glance.

Every signal has peak `amplitude` (a normalized command in (0, 1]): the experiment keeps it
well below 1 so the drone's own limits stay out of the data.
"""

from __future__ import annotations

import math

import numpy as np

# Feedback taps of maximum-length registers (Xilinx XAPP052), by register length.
_TAPS: dict[int, tuple[int, ...]] = {
    5: (5, 3), 6: (6, 5), 7: (7, 6), 8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9),
}


def _check(samples: int, hold_samples: int, amplitude: float) -> None:
    if samples < 1 or hold_samples < 1:
        raise ValueError(f"samples and hold_samples must be at least 1, got {samples}, "
                         f"{hold_samples}")
    if not 0 < amplitude <= 1:
        raise ValueError(f"amplitude must be in (0, 1], got {amplitude}")


def prbs(samples: int, hold_samples: int, amplitude: float, seed: int, order: int = 9
         ) -> np.ndarray:
    """±amplitude from an `order`-bit maximum-length register, each bit `hold_samples` long."""
    _check(samples, hold_samples, amplitude)
    if order not in _TAPS:
        raise ValueError(f"order must be one of {sorted(_TAPS)}, got {order}")
    period = 2**order - 1
    state = seed % period + 1  # any non-zero register: the seed only shifts the sequence
    bits = np.empty(math.ceil(samples / hold_samples), dtype=bool)
    for i in range(bits.size):
        bits[i] = bool(state & 1)
        feedback = 0
        for tap in _TAPS[order]:
            feedback ^= (state >> (order - tap)) & 1
        state = (state >> 1) | (feedback << (order - 1))
    signal: np.ndarray = np.where(np.repeat(bits, hold_samples)[:samples], amplitude, -amplitude)
    return signal


def multisine(samples: int, sample_period_s: float, band_hz: tuple[float, float],
              amplitude: float, seed: int) -> np.ndarray:
    """Sines at every multiple of 1 / (samples T) within `band_hz`, random phases, peak
    `amplitude`."""
    _check(samples, 1, amplitude)
    resolution_hz = 1.0 / (samples * sample_period_s)
    low, high = band_hz
    harmonics = np.arange(max(1, math.ceil(low / resolution_hz)),
                          math.floor(high / resolution_hz) + 1)
    if harmonics.size == 0 or high > 0.5 / sample_period_s:
        raise ValueError(f"band {band_hz} Hz holds no harmonic of {resolution_hz:.4g} Hz below "
                         f"the Nyquist frequency {0.5 / sample_period_s:g} Hz")
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * math.pi, harmonics.size)
    t = np.arange(samples) * sample_period_s
    signal = np.sin(2.0 * math.pi * resolution_hz * np.outer(t, harmonics) + phases).sum(axis=1)
    scaled: np.ndarray = amplitude * signal / np.max(np.abs(signal))
    return scaled


def steps(samples: int, hold_samples: int, amplitude: float) -> np.ndarray:
    """The staircase 0, +amplitude, 0, -amplitude, ..., each level `hold_samples` long."""
    _check(samples, hold_samples, amplitude)
    levels = np.array([0.0, amplitude, 0.0, -amplitude])
    signal: np.ndarray = levels[(np.arange(samples) // hold_samples) % 4]
    return signal
