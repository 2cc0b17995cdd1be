"""Planner parameters: one frozen dataclass whose field defaults are the documented defaults.

The `[planner]` table of `configs/default.toml` mirrors these values (a test keeps the two in
step); a `--config` file and then a scenario's own `[planner]` table override them key by key.
Units are in the names; the potential gains are in the units that make a force a velocity
command (m/s) under the path generator's unit mobility (see `field_follower`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from groundstation.config import require

Method = Literal["pfm", "mpfm", "mpfm+global"]
METHODS: tuple[Method, ...] = ("pfm", "mpfm", "mpfm+global")


@dataclass(frozen=True, slots=True)
class PlannerParams:
    """Everything the planner needs besides the map; see docs/planning.md for each one."""

    method: Method = "mpfm+global"
    # MPFM, eqs. (5)-(6).
    rho_p: float = 1.0  # attractive gain on d^2(q, q_goal) [1/s]
    rho_v: float = 0.25  # gain on the agent's velocity: viscous drag [dimensionless]
    alpha: float = 0.1  # repulsive gain [m^(4 - beta)/s]
    beta: float = 1.0  # exponent of d(q, q_goal) in the repulsion; >= 1 keeps eq. (6) bounded
    d0_m: float = 0.6  # influence distance of a point obstacle
    # Conventional PFM, eqs. (3)-(4): the defaults give it MPFM's attraction, and MPFM's
    # repulsion where d(q, q_goal) = 1 m, so the two differ only by the d(q, q_goal) factor.
    pfm_k1: float = 2.0  # attractive gain [1/s] (= 2 rho_p)
    pfm_k2: float = 0.1  # repulsive gain [m^4/s] (= alpha)
    # Obstacle model.
    safety_margin_m: float = 0.25  # the agent keeps this far from every obstacle and wall
    obstacle_spacing_m: float = 0.1  # spacing of the point obstacles along each outline
    # Path generation (field following).
    step_m: float = 0.1  # longest advance per step, at speed_mps
    speed_mps: float = 0.5  # speed cap of the agent along the path
    goal_tolerance_m: float = 0.1  # reached: within this distance of the goal
    stall_window_steps: int = 20  # progress is judged over this many steps
    stall_progress_m: float = 0.05  # least progress over the window before it is a stall
    max_steps: int = 2000  # timeout
    # Global layer (grid Dijkstra over the inflated map), method "mpfm+global".
    grid_resolution_m: float = 0.05  # cell size of the global grid
    route_clearance_m: float = 0.05  # extra clearance the global route keeps beyond the margin
    lookahead_m: float = 0.5  # the intermediate goal runs this far ahead along the route

    def __post_init__(self) -> None:
        for name in ("rho_p", "alpha", "d0_m", "pfm_k1", "pfm_k2", "step_m", "speed_mps",
                     "goal_tolerance_m", "obstacle_spacing_m", "stall_progress_m",
                     "grid_resolution_m", "lookahead_m"):
            require(getattr(self, name) > 0, name, "must be positive")
        require(self.rho_v >= 0, "rho_v", "must not be negative")
        require(self.beta >= 1, "beta", "must be >= 1 (below 1 the force of eq. (6) is "
                "unbounded at the goal)")
        require(self.safety_margin_m >= 0, "safety_margin_m", "must not be negative")
        require(self.stall_window_steps >= 1, "stall_window_steps", "must be at least 1")
        require(self.max_steps >= 1, "max_steps", "must be at least 1")
        require(self.route_clearance_m >= self.grid_resolution_m / 2, "route_clearance_m",
                "must be at least grid_resolution_m / 2 (so that grid edges between free "
                "cells never enter a safety region)")
        require(self.goal_tolerance_m >= self.step_m / 2, "goal_tolerance_m",
                "must be at least step_m / 2 (a fixed-length step could jump over it)")

    @property
    def dt_s(self) -> float:
        """The path generator's time step: a step at full speed advances exactly step_m."""
        return self.step_m / self.speed_mps
