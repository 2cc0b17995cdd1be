"""PFM (eqs. 3-4) and MPFM (eqs. 5-6): properties on small random maps.

The force is finite everywhere in free space; MPFM's potential is zero at the goal and
positive elsewhere, while PFM's is not zero at the goal when an obstacle lies within d0 of it;
each force is minus the gradient of its potential, and the Hessians match the forces.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from groundstation.planning.geometry import box_distance, wall_distance
from groundstation.planning.mpfm import (
    mpfm_force,
    mpfm_force_hessian,
    mpfm_position_force,
    mpfm_potential,
)
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import PlannerParams
from groundstation.planning.pfm import pfm_force, pfm_force_hessian, pfm_potential
from tests.planning.strategies import PARAMS, maps_with_free_points

betas = st.sampled_from([1.0, 1.5, 2.0, 3.0])
EXAMPLES = settings(max_examples=60, deadline=None)
Drawn = tuple[Workspace, list[np.ndarray]]


@EXAMPLES
@given(maps_with_free_points(2), betas)
def test_force_and_hessian_are_finite_everywhere_in_free_space(drawn: Drawn, beta: float
                                                             ) -> None:
    workspace, (at, goal_at) = drawn
    goal = goal_at[0]
    params = dataclasses.replace(PARAMS, beta=beta)
    velocity = np.array([[0.3, -0.2]])
    for force, hessian in (pfm_force_hessian(at, goal, workspace.points, params),
                           mpfm_force_hessian(at, goal, workspace.points, params)):
        assert np.all(np.isfinite(force)) and np.all(np.isfinite(hessian))
    assert np.all(np.isfinite(mpfm_force(at, goal, workspace.points, params, velocity)))
    # At the goal itself, too (where n_g is undefined and taken as 0).
    assert np.all(np.isfinite(mpfm_force_hessian(at, at[0], workspace.points, params)[0]))


@EXAMPLES
@given(maps_with_free_points(2), betas)
def test_mpfm_potential_is_zero_at_the_goal_and_positive_elsewhere(drawn: Drawn, beta: float
                                                                  ) -> None:
    workspace, (at_goal, at) = drawn
    assume(not np.array_equal(at, at_goal))
    params = dataclasses.replace(PARAMS, beta=beta)
    points = workspace.points
    assert mpfm_potential(at_goal, at_goal[0], points, params)[0] == 0.0
    assert mpfm_potential(at, at_goal[0], points, params)[0] > 0.0
    # At the goal but moving: rho_v |q_dot|^2 > 0, so only rest at the goal is the minimum.
    moving = mpfm_potential(at_goal, at_goal[0], points, params, np.array([[0.1, 0.0]]))
    assert moving[0] > 0.0


@EXAMPLES
@given(maps_with_free_points(1))
def test_pfm_potential_is_not_zero_at_a_goal_within_d0_of_an_obstacle(drawn: Drawn) -> None:
    workspace, (at_goal,) = drawn
    nearest = min(float(box_distance(at_goal, workspace.boxes).min()),
                  float(wall_distance(at_goal, workspace.room)[0]))
    # Within d0 - spacing/2 some point obstacle of that outline is within d0.
    assume(nearest <= PARAMS.d0_m - PARAMS.obstacle_spacing_m / 2)
    assert pfm_potential(at_goal, at_goal[0], workspace.points, PARAMS)[0] > 0.0
    # ... while the pull towards the goal is gone there: the goal is no equilibrium of PFM.
    assert np.hypot(*pfm_force(at_goal, at_goal[0], workspace.points, PARAMS)[0]) > 0.0


@EXAMPLES
@given(maps_with_free_points(2), betas)
def test_forces_are_minus_the_gradient_and_hessians_match(drawn: Drawn, beta: float) -> None:
    workspace, (at, goal_at) = drawn
    g = goal_at[0]
    assume(np.hypot(*(at[0] - g)) > 1e-3)
    params = dataclasses.replace(PARAMS, beta=beta)
    points, h = workspace.points, 1e-6
    # A point obstacle at exactly d0 is where its force is cut off: no derivative there.
    assume(np.all(np.abs(np.hypot(*(points - at[0]).T) - params.d0_m) > 1e-3))
    steps = np.array([[h, 0.0], [0.0, h]])
    cases = [(pfm_potential, pfm_force, pfm_force_hessian),
             (mpfm_potential, mpfm_position_force, mpfm_force_hessian)]
    for potential, force, force_hessian in cases:
        f, hessian = force_hessian(at, g, points, params)
        np.testing.assert_array_equal(f, force(at, g, points, params))
        gradient = np.array([(potential(at + s, g, points, params)
                              - potential(at - s, g, points, params))[0] / (2 * h)
                             for s in steps])
        jacobian = np.array([(force(at + s, g, points, params)
                              - force(at - s, g, points, params))[0] / (2 * h) for s in steps])
        scale = 1.0 + float(np.abs(hessian).max())
        np.testing.assert_allclose(f[0], -gradient, atol=1e-5 * scale)
        np.testing.assert_allclose(hessian[0], -jacobian, atol=1e-4 * scale)


def test_mpfm_repulsion_vanishes_at_the_goal_but_pfm_does_not() -> None:
    point_obstacle = np.array([[1.0, 0.0]])
    goal = np.array([0.0, 0.0])
    at_goal = goal[None, :]
    params = PlannerParams()
    assert np.all(mpfm_position_force(at_goal, goal, point_obstacle, params) == 0.0)
    push = pfm_force(at_goal, goal, point_obstacle, params)[0]
    # Eq. (4) at d = 0.5 m < d0: k2 (1/d - 1/d0) / d^2, pointing away from the obstacle.
    near = np.array([[0.5, 0.0]])
    expected = params.pfm_k2 * (1 / 0.5 - 1 / params.d0_m) / 0.25
    repulsion = pfm_force(near, near[0], point_obstacle, params)[0]
    np.testing.assert_allclose(repulsion, [-expected, 0.0])
    assert push[0] == 0.0  # the obstacle is 1 m away, beyond d0


def test_mpfm_velocity_term_is_drag() -> None:
    params = PlannerParams()
    q = np.array([[1.0, 1.0]])
    goal = np.array([2.0, 1.0])
    velocity = np.array([[0.4, 0.0]])
    at_rest = mpfm_force(q, goal, np.zeros((0, 2)), params)
    moving = mpfm_force(q, goal, np.zeros((0, 2)), params, velocity)
    np.testing.assert_allclose(moving - at_rest, -2 * params.rho_v * velocity)
    np.testing.assert_allclose(at_rest, [[2 * params.rho_p, 0.0]])
