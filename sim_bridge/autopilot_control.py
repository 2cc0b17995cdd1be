"""The emulated autopilot's inner loops: position -> velocity -> the eq. (1) stick input.

What a real ArduCopter or PX4 runs in GUIDED / OFFBOARD / LOITER / POSCTL / Hold, in the
smallest form that tracks a setpoint as they do, on the simulated drone's own plant (eq. 1:
horizontal body velocity v = K_v / (T s + 1) e^{-0.1 s} u, height h = K_h / (s (T_h s + 1))
e^{-0.1 s} u, heading psi = K_psi / (s (T_psi s + 1)) e^{-0.1 s} u). All in local NED, from the
vehicle's own estimate (`sim_bridge.mavlink.external_nav`), never the truth:

    horizontal:  v_cmd = v_ff + KP_POS (p_sp - p)                  (position target, if any)
                 |v_cmd| <= MAX_SPEED_MPS
                 u_body = (v_cmd + KP_VEL e + KI_VEL integral(e)) / K_v,  e = v_cmd - v
    vertical:    h_sp integrates the climb-rate demand (0: hold);
                 u_up = (climb + KP_ALT (h_sp - h)) / K_h
    heading:     psi_sp integrates the yaw-rate demand, or is the yaw target;
                 u_yaw = (rate + KP_YAW wrap(psi_sp - psi)) / K_psi

The feed-forward v_cmd / K_v is what makes the steady state exact on a non-integrating plant;
the proportional term speeds the 1.05 s plant up (closed loop about T / (1 + KP_VEL)) and the
integral takes out a steady drift; it integrates only small errors, so that the plant's own
lag in a transient (braking, a step) does not wind it up into a slow creep afterwards.
The measured step response is in docs/sim_bridge.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from groundstation.control.plant import PlantParams
from groundstation.types import Command, wrap_angle_rad

KP_POS = 1.0  # 1/s: position error -> velocity demand (ArduCopter's PSC_POSXY_P default)
KP_VEL = 4.0  # velocity error -> extra velocity reference (phase margin ~80 deg with 0.1 s)
KI_VEL = 2.0  # 1/s: integral of the velocity error (takes out drift) ...
INTEGRATE_BELOW_MPS = 0.05  # ... integrated only while the error is this small
INTEGRAL_LIMIT_MPS = 0.5
MAX_SPEED_MPS = 1.5  # horizontal speed limit of the position loop (WPNAV_SPEED-like)
KP_ALT = 1.0  # 1/s: height error -> climb rate (PSC_POSZ_P default)
MAX_CLIMB_MPS = 0.5
KP_YAW = 2.0  # 1/s: heading error -> yaw rate


@dataclass(frozen=True, slots=True)
class Target:
    """What the inner loops track, in local NED (m, m/s, rad clockwise from north).

    `north_east_m` None: velocity control only; `down_m` None: the climb rate moves the held
    height; `yaw_rad` None: the yaw rate turns the held heading."""

    north_east_m: tuple[float, float] | None = None
    velocity_ne_mps: tuple[float, float] = (0.0, 0.0)
    down_m: float | None = None
    climb_down_mps: float = 0.0  # NED: + = descending
    yaw_rad: float | None = None
    yaw_rate_radps: float = 0.0  # + = clockwise


@dataclass(frozen=True, slots=True)
class NavState:
    """The vehicle's estimate the loops close on: NED position and heading, body velocity."""

    north_m: float
    east_m: float
    down_m: float
    yaw_rad: float
    v_forward_mps: float
    v_right_mps: float


class InnerLoop:
    """Position, velocity, height and heading loops around one airframe's plant."""

    def __init__(self, plant: PlantParams) -> None:
        self._k_forward, self._k_right = plant.x.gain, plant.y.gain
        self._k_up, self._k_yaw = plant.altitude.gain, plant.yaw.gain
        self._integral = (0.0, 0.0)  # body forward, right
        self._down_sp: float | None = None
        self._yaw_sp: float | None = None

    def reset(self) -> None:
        """Forget the integrators and held height / heading (a new mode or target kind)."""
        self._integral = (0.0, 0.0)
        self._down_sp = self._yaw_sp = None

    def step(self, target: Target, nav: NavState, dt_s: float) -> Command:
        vn, ve = target.velocity_ne_mps
        if target.north_east_m is not None:
            vn += KP_POS * (target.north_east_m[0] - nav.north_m)
            ve += KP_POS * (target.north_east_m[1] - nav.east_m)
        speed = math.hypot(vn, ve)
        if speed > MAX_SPEED_MPS:
            vn, ve = vn * MAX_SPEED_MPS / speed, ve * MAX_SPEED_MPS / speed
        c, s = math.cos(nav.yaw_rad), math.sin(nav.yaw_rad)
        want_f, want_r = c * vn + s * ve, -s * vn + c * ve
        err_f, err_r = want_f - nav.v_forward_mps, want_r - nav.v_right_mps
        i_f, i_r = self._integral
        if max(abs(err_f), abs(err_r)) < INTEGRATE_BELOW_MPS:
            i_f = _clamp(i_f + KI_VEL * err_f * dt_s, INTEGRAL_LIMIT_MPS)
            i_r = _clamp(i_r + KI_VEL * err_r * dt_s, INTEGRAL_LIMIT_MPS)
            self._integral = (i_f, i_r)
        forward = (want_f + KP_VEL * err_f + i_f) / self._k_forward
        right = (want_r + KP_VEL * err_r + i_r) / self._k_right
        return Command(
            forward=_clamp(forward, 1.0),
            left=_clamp(-right, 1.0),
            up=_clamp(self._up(target, nav, dt_s), 1.0),
            yaw_ccw=_clamp(-self._yaw_rate(target, nav, dt_s) / self._k_yaw, 1.0),
        )

    def _up(self, target: Target, nav: NavState, dt_s: float) -> float:
        """Climb-rate demand plus a height hold, as a command of the integrating plant."""
        climb = _clamp(-target.climb_down_mps, MAX_CLIMB_MPS)
        if target.down_m is not None:
            self._down_sp = target.down_m
        elif self._down_sp is None:
            self._down_sp = nav.down_m
        else:
            self._down_sp -= climb * dt_s
        rate = climb + KP_ALT * (nav.down_m - self._down_sp)  # up = + when below the target
        return _clamp(rate, MAX_CLIMB_MPS) / self._k_up

    def _yaw_rate(self, target: Target, nav: NavState, dt_s: float) -> float:
        """Clockwise yaw rate: the demand plus a heading hold."""
        if target.yaw_rad is not None:
            self._yaw_sp = target.yaw_rad
        elif self._yaw_sp is None:
            self._yaw_sp = nav.yaw_rad
        else:
            self._yaw_sp = wrap_angle_rad(self._yaw_sp + target.yaw_rate_radps * dt_s)
        return target.yaw_rate_radps + KP_YAW * wrap_angle_rad(self._yaw_sp - nav.yaw_rad)


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))
