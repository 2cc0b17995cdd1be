"""Predictions of moving obstacles, their growing uncertainty, the space-time conflict with our
path and the discs a re-plan avoids (groundstation/planning/moving_obstacles.py)."""

from __future__ import annotations

import math

import pytest

from groundstation.flight.moving import MovingObstacle
from groundstation.planning.moving_obstacles import (
    MovingParams,
    first_conflict,
    flown,
    has_way,
    predict,
    sigma_at,
    swept_discs,
    walk,
)

PARAMS = MovingParams(horizon_s=3.0, step_s=0.25, k_sigma=2.0, sigma_growth_mps=0.05,
                      max_sigma_m=0.3, body_radius_m=0.2, safety_margin_m=0.25)


def obstacle(x: float, y: float, vx: float = 0.0, vy: float = 0.0, *, seen_s: float = 10.0,
             sigma: float = 0.05, intent: tuple[tuple[float, float], ...] = ()
             ) -> MovingObstacle:
    return MovingObstacle("peer:bravo", x, y, vx, vy, 0.2, sigma, seen_s, intent)


def test_a_prediction_is_a_straight_line_at_its_velocity() -> None:
    o = obstacle(1.0, 2.0, 0.3, -0.1)
    assert predict(o, 12.0) == pytest.approx((1.6, 1.8))
    assert predict(o, 9.0) == pytest.approx((1.0, 2.0))  # never before it was seen


def test_an_intent_is_walked_at_its_speed_and_held_at_its_end() -> None:
    # 0.5 m/s along (1, 1) -> (2, 1) -> (2, 3): 1.5 m after 3 s is half-way up the second leg.
    o = obstacle(1.0, 1.0, 0.0, 0.5, intent=((2.0, 1.0), (2.0, 3.0)))
    assert predict(o, 13.0) == pytest.approx((2.0, 1.5))
    assert predict(o, 30.0) == pytest.approx((2.0, 3.0))
    assert walk(((0.0, 0.0), (0.0, 0.0), (1.0, 0.0)), 0.5) == pytest.approx((0.5, 0.0))


def test_uncertainty_grows_with_the_prediction_age_up_to_its_cap() -> None:
    o = obstacle(0.0, 0.0, sigma=0.05)
    assert sigma_at(o, 10.0, PARAMS) == pytest.approx(0.05)
    assert sigma_at(o, 14.0, PARAMS) == pytest.approx(0.25)
    assert sigma_at(o, 1000.0, PARAMS) == pytest.approx(0.3)


def test_a_path_that_crosses_a_walker_ahead_of_it_conflicts_in_time() -> None:
    # We fly +x along y = 1 at 0.3 m/s from x = 0; it walks -y along x = 0.9 from y = 2.2 at
    # 0.4 m/s: both reach (0.9, 1) near t = 3 s.
    ours = flown(((0.0, 1.0), (3.0, 1.0)), 0.3, PARAMS)
    walker = obstacle(0.9, 2.2, 0.0, -0.4)
    conflict = first_conflict(ours, 10.0, [walker], PARAMS)
    assert conflict is not None and conflict.key == "peer:bravo"
    assert 1.0 < conflict.in_s < 3.0
    assert conflict.distance_m < conflict.needed_m


def test_the_same_walker_going_the_other_way_is_no_conflict() -> None:
    ours = flown(((0.0, 1.0), (3.0, 1.0)), 0.3, PARAMS)
    assert first_conflict(ours, 10.0, [obstacle(0.9, 2.2, 0.0, 0.4)], PARAMS) is None


def test_a_silent_obstacle_grows_until_it_blocks_a_path_that_passed_it() -> None:
    # Flying at it along y = 0, stopping 1.2 m from its centre: clear while fresh (sigma 0.2
    # m at the horizon's end: 0.2 + 0.2 + 0.25 + 2 sigma = 1.05 m), in conflict once its
    # sigma has grown past 0.275 m.
    ours = flown(((-0.3, 0.0), (0.0, 0.0)), 0.3, PARAMS)
    still = obstacle(1.2, 0.0, seen_s=10.0)
    assert first_conflict(ours, 10.0, [still], PARAMS) is None
    conflict = first_conflict(ours, 20.0, [still], PARAMS)
    assert conflict is not None and conflict.in_s > 0.0


def test_inside_a_disc_already_only_coming_closer_is_a_conflict() -> None:
    still = obstacle(0.5, 0.0, seen_s=10.0)
    away = flown(((0.0, 0.0), (-3.0, 0.0)), 0.3, PARAMS)
    along = flown(((0.0, 0.0), (0.0, 0.03)), 0.3, PARAMS)  # no closer than DEEPER_M
    closer = flown(((0.0, 0.0), (3.0, 0.0)), 0.3, PARAMS)
    assert first_conflict(away, 10.0, [still], PARAMS) is None
    assert first_conflict(along, 10.0, [still], PARAMS) is None
    conflict = first_conflict(closer, 10.0, [still], PARAMS)
    assert conflict is not None and conflict.in_s == pytest.approx(0.25)  # 7.5 cm closer


def test_swept_discs_follow_the_prediction_and_grow() -> None:
    o = obstacle(1.0, 1.0, 0.5, 0.0)
    discs = swept_discs(o, 10.0, PARAMS)
    assert len(discs) == len(PARAMS.offsets_s) == 13
    assert discs[0][:2] == pytest.approx((1.0, 1.0))
    assert discs[-1][:2] == pytest.approx((2.5, 1.0))
    assert discs[-1][2] > discs[0][2] == pytest.approx(0.2 + 0.2 + 2 * 0.05)
    # Where it is now, as uncertain as at the horizon's end (sigma 0.2 m): 0.2 + 0.2 + 0.1
    # + 2 x 0.2.
    at_place = swept_discs(o, 10.0, PARAMS, at_place=True, extra_m=0.1)
    assert at_place == (pytest.approx((1.0, 1.0, 0.9)),)
    assert len(swept_discs(obstacle(1.0, 1.0), 10.0, PARAMS)) == 1  # standing still


def test_right_of_way_is_a_total_order_on_names() -> None:
    names = ["delta", "alpha", "charlie", "bravo"]
    for a in names:
        for b in names:
            if a != b:
                assert has_way(a, b) != has_way(b, a)
    assert has_way("alpha", "bravo") and not has_way("bravo", "alpha")
    assert math.isclose(PARAMS.offsets_s[-1], 3.0)
