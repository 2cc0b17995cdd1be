"""Intermediate goals along a route."""

from __future__ import annotations

import math

import numpy as np

from groundstation.planning.route_tracker import RouteTracker


def test_carrot_runs_the_lookahead_ahead_and_ends_at_the_goal() -> None:
    route = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    tracker = RouteTracker(route, 0.5)
    carrot, remaining = tracker.update(np.array([0.0, 0.1]))
    np.testing.assert_allclose(carrot, [0.5, 0.0])
    assert math.isclose(remaining, math.hypot(0.5, 0.1) + 3.5)
    carrot, _ = tracker.update(np.array([1.8, 0.05]))
    np.testing.assert_allclose(carrot, [2.0, 0.3])  # around the corner
    carrot, remaining = tracker.update(np.array([2.0, 1.9]))
    np.testing.assert_array_equal(carrot, [2.0, 2.0])
    assert math.isclose(remaining, 0.1)


def test_progress_never_jumps_to_a_later_leg_that_passes_close_by() -> None:
    # A hairpin: the return leg passes 0.2 m from the first one, beyond the lookahead's reach.
    route = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 0.2], [0.0, 0.2]])
    tracker = RouteTracker(route, 0.5)
    tracker.update(np.array([0.5, 0.15]))  # nearer to the return leg, but that is far ahead
    assert math.isclose(tracker.progress_m, 0.5)


def test_infinite_lookahead_is_the_goal_itself() -> None:
    tracker = RouteTracker(np.array([[0.0, 0.0], [3.0, 4.0]]), math.inf)
    carrot, remaining = tracker.update(np.array([0.0, 4.0]))
    np.testing.assert_array_equal(carrot, [3.0, 4.0])
    assert remaining == 3.0
