"""The loop as built: the `DiscretePd` object on the `DiscretePlant` model, at the loop period.

`tuning.py` reports the continuous loop with the hold's lag as an extra T / 2 of dead time.
This module measures the real sampled loop, to show that the approximation describes it:

- its frequency response L(e^{jwT}) = C_e(z) P(z) + C_r(z) P_rate(z), where the controller's
  two pulse responses (from the error and from the measured rate to the command) are
  measured by feeding the `DiscretePd` itself a small impulse, and P, P_rate are the exact
  pulse transfer functions of `DiscretePlant`;
- its step response: the same objects in closed loop, one tick at a time.
"""

from __future__ import annotations

import numpy as np

from groundstation.control.pd import DiscretePd, PdGains
from groundstation.control.plant import AxisPlant, DiscretePlant

_IMPULSE = 1e-6  # small enough that neither saturation nor the rate limit acts
_IMPULSE_TICKS = 600


def controller_pulse_responses(
    gains: PdGains, dt_s: float, omega_rad_s: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(C_e, C_r) at e^{jwT}: command per unit error and per unit measured rate."""
    z_powers = np.exp(-1j * np.outer(np.arange(_IMPULSE_TICKS), omega_rad_s * dt_s))
    responses = []
    for kick in ("error", "rate"):
        pd = DiscretePd(gains, dt_s)
        pulse = []
        for k in range(_IMPULSE_TICKS):
            value = _IMPULSE if k == 0 else 0.0
            if kick == "error":
                pulse.append(pd.update(value, measured_rate=0.0))
            else:
                pulse.append(pd.update(0.0, measured_rate=value))
        responses.append((np.array(pulse) / _IMPULSE) @ z_powers)
    return responses[0], responses[1]


def sampled_loop_response(
    plant: AxisPlant, gains: PdGains, dt_s: float, omega_rad_s: np.ndarray
) -> np.ndarray:
    """L(e^{jwT}) of the PD on the plant, broken at the plant input (negative feedback)."""
    omega = np.asarray(omega_rad_s, dtype=float)
    model = DiscretePlant(plant, dt_s)
    c_error, c_rate = controller_pulse_responses(gains, dt_s, omega)
    output = model.frequency_response(omega)
    rate = model.frequency_response(omega, of="rate")
    loop: np.ndarray = c_error * output - c_rate * rate
    return loop


def sampled_step(
    plant: AxisPlant, gains: PdGains, dt_s: float, step: float, duration_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """(times, output) of the closed loop after a reference step of `step` at t = 0."""
    model = DiscretePlant(plant, dt_s)
    pd = DiscretePd(gains, dt_s)
    ticks = round(duration_s / dt_s) + 1
    outputs = np.empty(ticks)
    for k in range(ticks):
        outputs[k] = model.output
        model.step(pd.update(step - model.output, measured_rate=model.rate))
    return np.arange(ticks) * dt_s, outputs
