"""Modified potential field method (MPFM), eqs. (5) and (6), in vector form.

    U     = U_att + U_rep
    U_att = rho_p d_g^2 + rho_v |q_dot|^2,                 d_g = d(q, q_goal)
    U_rep = sum_i 1/2 alpha (1/d_i - 1/d0)^2 d_g^beta       over point obstacles, d_i <= d0
    F_att = -2 rho_p (q - q_goal) - 2 rho_v q_dot
    F_rep = sum_i F_rep1,i + F_rep2,i
    F_rep1,i =  alpha (1/d_i - 1/d0) d_g^beta / d_i^2 n_i          away from obstacle i
    F_rep2,i = -alpha beta / 2 (1/d_i - 1/d0)^2 d_g^(beta-1) n_g   towards the goal

with n_i = (q - q_i)/d_i and n_g = (q - q_goal)/d_g (taken as 0 at the goal). The factor
d_g^beta makes the repulsion vanish at the goal, so U = 0 exactly at the goal and at rest and
U > 0 everywhere else: the goal is the unique global minimum (sec. IV.B).

With Phi = sum_i 1/2 (1/d_i - 1/d0)^2 and g = d_g^beta, U_rep = alpha g Phi, and the Hessian
of the position part of U (used by the path generator's step rule) is

    grad^2 U = 2 rho_p I + alpha (g grad^2 Phi + grad Phi grad g^T + grad g grad Phi^T
                                  + Phi grad^2 g)
    grad g = beta d_g^(beta-1) n_g,   grad^2 g = beta d_g^(beta-2) ((beta-2) n_g n_g^T + I)

(grad^2 g is taken as 0 exactly at the goal when beta < 2, where it has no limit).
"""

from __future__ import annotations

import numpy as np

from groundstation.planning.geometry import Array
from groundstation.planning.params import PlannerParams
from groundstation.planning.pfm import EYE, Repulsion


def _goal_terms(q: Array, goal: Array, beta: float) -> tuple[Array, Array, Array, Array]:
    """d_g (K,), n_g (K, 2) (0 where q is the goal), g = d_g^beta (K,) and grad g (K, 2)."""
    to_goal = q - goal
    d_goal = np.hypot(to_goal[:, 0], to_goal[:, 1])
    n_goal = to_goal / np.where(d_goal > 0.0, d_goal, 1.0)[:, None]
    grad_g = (beta * d_goal ** (beta - 1.0))[:, None] * n_goal
    return d_goal, n_goal, d_goal**beta, grad_g


def mpfm_potential(
    q: Array, goal: Array, points: Array, params: PlannerParams, velocity: Array | None = None
) -> Array:
    """(K,) total potential U of eq. (5) at each of the K points q (at rest by default)."""
    d_goal, _, g, _ = _goal_terms(q, goal, params.beta)
    attraction = params.rho_p * d_goal**2
    if velocity is not None:
        attraction = attraction + params.rho_v * np.einsum("kj,kj->k", velocity, velocity)
    phi = Repulsion.at(q, points, params.d0_m).potential
    potential: Array = attraction + params.alpha * phi * g
    return potential


def _position_force(q: Array, g: Array, grad_g: Array, goal: Array, repulsion: Repulsion,
                    params: PlannerParams) -> Array:
    """The position part of eq. (6) (all but -2 rho_v q_dot). With Phi the repulsion's
    `potential`, F_rep1 = alpha g F_Phi and F_rep2 = -alpha beta Phi d_g^(beta-1) n_g =
    -alpha Phi grad g."""
    repel = g[:, None] * repulsion.force - repulsion.potential[:, None] * grad_g
    force: Array = -2.0 * params.rho_p * (q - goal) + params.alpha * repel
    return force


def mpfm_position_force(q: Array, goal: Array, points: Array, params: PlannerParams) -> Array:
    """(K, 2) the part of eq. (6) that depends on position only (all but -2 rho_v q_dot)."""
    _, _, g, grad_g = _goal_terms(q, goal, params.beta)
    return _position_force(q, g, grad_g, goal, Repulsion.at(q, points, params.d0_m), params)


def mpfm_force(
    q: Array, goal: Array, points: Array, params: PlannerParams, velocity: Array | None = None
) -> Array:
    """(K, 2) total force F of eq. (6) at each of the K points q moving at `velocity`."""
    force = mpfm_position_force(q, goal, points, params)
    if velocity is None:
        return force
    total: Array = force - 2.0 * params.rho_v * velocity
    return total


def mpfm_force_hessian(
    q: Array, goal: Array, points: Array, params: PlannerParams
) -> tuple[Array, Array]:
    """(K, 2) position force of eq. (6) and (K, 2, 2) Hessian of the position part of U."""
    repulsion = Repulsion.at(q, points, params.d0_m)
    if not repulsion.near.any():  # only the attraction acts: the common case in open space
        return -2.0 * params.rho_p * (q - goal), np.broadcast_to(2.0 * params.rho_p * EYE,
                                                                 (len(q), 2, 2))
    beta = params.beta
    d_goal, n_goal, g, grad_g = _goal_terms(q, goal, beta)
    force = _position_force(q, g, grad_g, goal, repulsion, params)
    at_goal = d_goal == 0.0
    curvature = np.where(at_goal, 2.0 if beta == 2.0 else 0.0,
                         beta * np.where(at_goal, 1.0, d_goal) ** (beta - 2.0))
    hess_g = curvature[:, None, None] * (
        (beta - 2.0) * n_goal[:, :, None] * n_goal[:, None, :] + EYE)
    cross = -repulsion.force[:, :, None] * grad_g[:, None, :]  # grad Phi grad g^T
    hessian: Array = 2.0 * params.rho_p * EYE + params.alpha * (
        g[:, None, None] * repulsion.hessian + cross + cross.transpose(0, 2, 1)
        + repulsion.potential[:, None, None] * hess_g
    )
    return force, hessian
