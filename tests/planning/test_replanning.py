"""Fig. 8: plan over the known map, move, sense, and re-plan from the current position."""

from __future__ import annotations

import numpy as np

from groundstation.planning.params import PlannerParams
from groundstation.planning.replanning import navigate, path_blocked, path_blocked_by_any
from groundstation.scenario import Obstacle, Room

ROOM = Room(0.0, 3.5, 0.0, 3.5)
PARAMS = PlannerParams()


def test_path_blocked_is_the_safety_region_of_the_obstacle() -> None:
    box = Obstacle(1.0, 1.0, 0.5, 0.5)
    path = [(0.0, 0.7), (3.0, 0.7)]  # 0.3 m below the box
    assert not path_blocked(path, box, 0.25)
    assert path_blocked(path, box, 0.35)
    assert path_blocked([(1.2, 1.2)], box, 0.25)
    assert not path_blocked([(2.0, 2.0)], box, 0.25)


def test_blocked_by_any_of_several_obstacles_is_blocked_by_one_of_them() -> None:
    boxes = [Obstacle(1.0, 1.0, 0.5, 0.5), Obstacle(2.5, 0.0, 0.3, 0.3)]
    for path in ([(0.0, 0.7), (3.0, 0.7)], [(0.0, 0.2), (2.0, 0.2)], [(1.2, 1.2)], [(3.4, 3.4)]):
        for margin in (0.05, 0.25, 0.35):
            assert path_blocked_by_any(path, boxes, margin) == any(
                path_blocked(path, box, margin) for box in boxes)
    assert not path_blocked_by_any([(1.2, 1.2)], [], 0.25)


def test_an_unknown_obstacle_on_the_way_is_sensed_in_range_and_re_planned_around() -> None:
    hidden = Obstacle(1.5, 1.5, 0.5, 0.5)
    navigation = navigate(ROOM, [], [hidden], (0.3, 1.6), (3.0, 1.9), PARAMS, 1.0, "mpfm+global")
    assert navigation.outcome == "reached"
    assert navigation.replans == 1 and navigation.sensed == (0,)
    # Sensed on the first waypoint within 1 m of the box, not earlier and not later.
    replan = np.array(navigation.replan_points[0])
    distances = [max(hidden.x_m - x, 0.0) for x, _ in navigation.path]
    first_in_range = next(i for i, d in enumerate(distances) if d <= 1.0)
    np.testing.assert_array_equal(replan, navigation.path[first_in_range])
    # The first plan ran through the obstacle, the flown path keeps clear of it.
    assert path_blocked(navigation.plans[0].waypoints, hidden, PARAMS.safety_margin_m)
    assert not path_blocked(navigation.path, hidden, PARAMS.safety_margin_m)


def test_a_sensed_obstacle_off_the_path_does_not_re_plan() -> None:
    aside = Obstacle(1.5, 2.6, 0.5, 0.5)
    navigation = navigate(ROOM, [], [aside], (0.5, 1.0), (3.0, 1.0), PARAMS, 2.0, "mpfm")
    assert navigation.sensed == (0,)
    assert navigation.replans == 0 and navigation.outcome == "reached"


def test_an_obstacle_sensed_too_late_is_a_collision() -> None:
    hidden = Obstacle(1.5, 1.25, 0.5, 1.0)
    navigation = navigate(ROOM, [], [hidden], (0.5, 1.75), (3.0, 1.75), PARAMS, 0.1, "mpfm")
    assert navigation.outcome == "collision"
    assert navigation.min_clearance_m >= PARAMS.safety_margin_m - PARAMS.step_m
