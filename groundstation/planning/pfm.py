"""Conventional potential field method, eqs. (3) and (4), in vector form.

    U     = U_att + U_rep
    U_att = 1/2 k1 d^2(q, q_goal)
    U_rep = sum_i 1/2 k2 (1/d_i - 1/d0)^2          over point obstacles with d_i <= d0
    F_att = -k1 (q - q_goal)
    F_rep = sum_i k2 (1/d_i - 1/d0) (1/d_i^2) n_i,  n_i = (q - q_i) / d_i

`d_i` is the distance to point obstacle i of the decomposition; F = -grad U, so each
repulsion points away from its obstacle. The Hessian of U (which the path generator's step
rule uses) follows from each repulsion being radial, U_i = phi(d_i):

    grad^2 U_i = phi''(d_i) n_i n_i^T + phi'(d_i) / d_i (I - n_i n_i^T)
    phi'  = -k2 (1/d_i - 1/d0) / d_i^2,    phi'' = k2 (3/d_i - 2/d0) / d_i^3

Every function takes K query points at once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import numpy.typing as npt

from groundstation.planning.geometry import Array
from groundstation.planning.params import PlannerParams

EYE = np.eye(2)


@dataclass(frozen=True, eq=False)
class Repulsion:
    """Per query point k and point obstacle i, zero beyond d0: the offsets q - q_i (K, N, 2),
    the distances d_i capped at d0 (K, N), whether d_i <= d0 (K, N), and, computed when first
    asked for, the unit vectors n_i away from the obstacle and the excess 1/d_i - 1/d0."""

    offset: Array
    distance: Array
    near: npt.NDArray[np.bool_]
    d0_m: float

    @classmethod
    def at(cls, q: Array, points: Array, d0_m: float) -> Repulsion:
        offset = q[:, None, :] - points[None, :, :]
        distance = np.sqrt(np.einsum("knj,knj->kn", offset, offset))
        # Beyond d0 every term is zero anyway.
        return cls(offset, np.minimum(distance, d0_m), distance <= d0_m, d0_m)

    @cached_property
    def unit(self) -> Array:
        unit: Array = self.offset / self.distance[..., None]
        return unit

    @cached_property
    def excess(self) -> Array:
        # Beyond d0 the capped distance is exactly d0, so the excess is exactly 0 there.
        excess: Array = 1.0 / self.distance - 1.0 / self.d0_m
        return excess

    @cached_property
    def potential(self) -> Array:
        """(K,) sum_i 1/2 (1/d_i - 1/d0)^2: the repulsive potential per unit gain."""
        total: Array = 0.5 * np.einsum("kn,kn->k", self.excess, self.excess)
        return total

    @cached_property
    def force(self) -> Array:
        """(K, 2) -grad of `potential`: sum_i (1/d_i - 1/d0) / d_i^2 n_i."""
        weight = self.excess / (self.distance * self.distance)
        force: Array = np.matmul(weight[:, None, :], self.unit)[:, 0, :]
        return force

    @cached_property
    def hessian(self) -> Array:
        """(K, 2, 2) grad^2 of `potential` (see the module docstring, with k2 = 1)."""
        inverse = 1.0 / self.distance
        inverse_cubed = inverse * inverse * inverse
        tangential = -self.excess * inverse_cubed  # phi'(d) / d, zero beyond d0
        # phi''(d) - phi'(d) / d along n_i n_i^T, zero beyond d0
        radial = np.where(self.near, (inverse + 3.0 * self.excess) * inverse_cubed, 0.0)
        outer = np.matmul(self.unit.transpose(0, 2, 1) * radial[:, None, :], self.unit)
        hessian: Array = outer + tangential.sum(axis=1)[:, None, None] * EYE
        return hessian


def pfm_potential(q: Array, goal: Array, points: Array, params: PlannerParams) -> Array:
    """(K,) total potential U of eq. (3) at each of the K points q."""
    to_goal = q - goal
    attraction = 0.5 * params.pfm_k1 * np.einsum("kj,kj->k", to_goal, to_goal)
    potential: Array = attraction + params.pfm_k2 * Repulsion.at(q, points,
                                                                 params.d0_m).potential
    return potential


def pfm_force(q: Array, goal: Array, points: Array, params: PlannerParams) -> Array:
    """(K, 2) total force F of eq. (4) at each of the K points q."""
    repulsion = Repulsion.at(q, points, params.d0_m)
    force: Array = -params.pfm_k1 * (q - goal) + params.pfm_k2 * repulsion.force
    return force


def pfm_force_hessian(
    q: Array, goal: Array, points: Array, params: PlannerParams
) -> tuple[Array, Array]:
    """(K, 2) force of eq. (4) and (K, 2, 2) Hessian of U of eq. (3), from one evaluation."""
    repulsion = Repulsion.at(q, points, params.d0_m)
    if not repulsion.near.any():  # only the attraction acts: the common case in open space
        return -params.pfm_k1 * (q - goal), np.broadcast_to(params.pfm_k1 * EYE, (len(q), 2, 2))
    force: Array = -params.pfm_k1 * (q - goal) + params.pfm_k2 * repulsion.force
    hessian: Array = params.pfm_k1 * EYE + params.pfm_k2 * repulsion.hessian
    return force, hessian
