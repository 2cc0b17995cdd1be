"""The step rule and the honest outcomes of field following."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.planning.field_follower import stable_step
from groundstation.planning.params import PlannerParams
from groundstation.planning.planner import plan_path
from groundstation.scenario import Obstacle, Room

ROOM = Room(0.0, 3.5, 0.0, 3.5)
entry = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(entry, entry, entry, st.floats(0.01, 0.5), entry, entry)
def test_stable_step_solves_the_linearly_implicit_equation(
    a: float, b: float, c: float, dt: float, vx: float, vy: float
) -> None:
    hessian = np.array([[a, b], [b, c]])
    velocity = np.array([vx, vy])
    values, vectors = np.linalg.eigh(hessian)
    positive = vectors @ np.diag(np.maximum(values, 0.0)) @ vectors.T
    delta = stable_step(velocity, hessian, dt)
    np.testing.assert_allclose((np.eye(2) + dt * positive) @ delta, dt * velocity,
                               atol=1e-9 * (1.0 + abs(dt * velocity).max()))


def test_stable_step_never_overshoots_a_stiff_well() -> None:
    # U = 1/2 k x^2 with k dt = 50: an explicit step would jump 49 times past the minimum.
    k, dt = 500.0, 0.1
    x = 0.2
    delta = stable_step(np.array([-k * x, 0.0]), np.array([[k, 0.0], [0.0, 0.0]]), dt)
    assert -x < delta[0] < 0.0
    assert delta[1] == 0.0


def test_reached_only_within_the_tolerance_and_the_path_is_honest() -> None:
    params = PlannerParams()
    result = plan_path(ROOM, [], (0.5, 0.5), (3.0, 3.0), params, "mpfm")
    assert result.outcome == "reached"
    end = np.array(result.waypoints[-1])
    assert np.hypot(*(end - [3.0, 3.0])) <= params.goal_tolerance_m
    steps = np.diff(np.array(result.waypoints), axis=0)
    assert np.all(np.hypot(steps[:, 0], steps[:, 1]) <= params.step_m + 1e-12)
    # A tighter tolerance is honoured too, and the path then ends closer.
    tight = dataclasses.replace(params, goal_tolerance_m=0.03, step_m=0.05)
    closer = plan_path(ROOM, [], (0.5, 0.5), (3.0, 3.0), tight, "mpfm")
    assert closer.outcome == "reached"
    assert np.hypot(*(np.array(closer.waypoints[-1]) - [3.0, 3.0])) <= 0.03


def test_too_few_steps_is_a_timeout_not_reached() -> None:
    params = dataclasses.replace(PlannerParams(), max_steps=10)
    result = plan_path(ROOM, [], (0.5, 0.5), (3.0, 3.0), params, "mpfm")
    assert result.outcome == "timeout" and not result.reached
    assert result.steps == 10


def test_a_local_minimum_is_a_stall_short_of_the_goal() -> None:
    wall = Obstacle(1.5, 1.0, 0.4, 1.5)  # straight across the line, symmetric about it
    params = PlannerParams()
    result = plan_path(ROOM, [wall], (0.5, 1.75), (3.0, 1.75), params, "pfm")
    assert result.outcome == "stall"
    end = np.array(result.waypoints[-1])
    assert np.hypot(*(end - [3.0, 1.75])) > params.goal_tolerance_m
    assert end[0] < wall.x_m - params.safety_margin_m  # held off in front of the obstacle
    assert abs(end[1] - 1.75) < 1e-9  # and the symmetric field kept it on the line


def test_start_in_a_safety_region_or_goal_unreachable_are_reported_not_raised() -> None:
    box = Obstacle(1.0, 1.0, 1.0, 1.0)
    params = PlannerParams()
    inside = plan_path(ROOM, [box], (0.9, 1.5), (3.0, 3.0), params)
    assert inside.outcome == "collision" and inside.waypoints == ((0.9, 1.5),)
    goal_blocked = plan_path(ROOM, [box], (0.5, 0.5), (1.5, 1.5), params)
    assert goal_blocked.outcome == "no_path" and "goal" in goal_blocked.reason
    nan_start = plan_path(ROOM, [box], (float("nan"), 0.5), (3.0, 3.0), params)
    assert nan_start.outcome == "no_path" and nan_start.waypoints == ()
    nan_box = plan_path(ROOM, [Obstacle(float("nan"), 1.0, 1.0, 1.0)], (0.5, 0.5), (3.0, 3.0),
                        params)
    assert nan_box.outcome == "no_path"


def test_a_field_that_leads_into_an_obstacle_is_a_collision() -> None:
    # A repulsion far too weak to hold the agent off the box it is pulled straight at.
    weak = dataclasses.replace(PlannerParams(), pfm_k2=1e-4)
    result = plan_path(ROOM, [Obstacle(1.5, 1.25, 0.5, 1.0)], (0.5, 1.75), (3.0, 1.75), weak,
                       "pfm")
    assert result.outcome == "collision"
    last = np.array(result.waypoints[-1])
    assert last[0] <= 1.5 - weak.safety_margin_m  # the path stops before the safety region


def test_a_start_within_the_tolerance_is_reached_without_moving() -> None:
    result = plan_path(ROOM, [], (3.0, 2.95), (3.0, 3.0), PlannerParams(), "mpfm")
    assert result.outcome == "reached" and result.waypoints == ((3.0, 2.95),)
