"""The shipped scenarios reproduce the paper's findings, and the global layer completes them.

- PFM fails Fig. 6 (goal near obstacles) and Fig. 7 (collinear) by a local minimum, as in
  the paper; MPFM reaches Fig. 6.
- `mpfm+global` reaches every solvable scenario, never closer to an obstacle than the margin.
- Re-planning happens in the rooms with unknown obstacles.
- The unsolvable room is `no_path`, found without following any field.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from groundstation.planning.params import METHODS, Method
from groundstation.planning.replanning import Navigation
from groundstation.planning.scenario_navigation import navigate_scenario
from groundstation.scenario import Scenario, load_scenario
from tests.planning.shipped import PARTLY_UNKNOWN, SCENARIOS, SOLVABLE
from tests.support.paths import CONFIGS


@cache
def scenario(name: str) -> Scenario:
    return load_scenario(CONFIGS / f"{name}.toml")


@cache
def run(name: str, method: Method) -> Navigation:
    return navigate_scenario(scenario(name), method)


@pytest.mark.parametrize("name", ["fig6_goal_near_obstacles", "fig7_collinear"])
def test_pfm_is_trapped_short_of_the_goal(name: str) -> None:
    navigation = run(name, "pfm")
    goal = np.array(scenario(name).mission.goal)
    assert navigation.outcome == "stall"
    assert np.hypot(*(np.array(navigation.path[-1]) - goal)) > 0.3


def test_mpfm_reaches_the_goal_near_obstacles() -> None:
    assert run("fig6_goal_near_obstacles", "mpfm").outcome == "reached"


@pytest.mark.parametrize("name", ["fig7_collinear", "u_trap"])
def test_mpfm_alone_cannot_leave_the_collinear_case_or_a_trap(name: str) -> None:
    assert run(name, "mpfm").outcome == "stall"


@pytest.mark.parametrize("name", SOLVABLE)
def test_mpfm_global_reaches_every_solvable_scenario_safely(name: str) -> None:
    navigation = run(name, "mpfm+global")
    params = scenario(name).planner
    assert navigation.outcome == "reached", navigation.reason
    assert navigation.min_clearance_m >= params.safety_margin_m
    end = np.array(navigation.path[-1])
    assert np.hypot(*(end - scenario(name).mission.goal)) <= params.goal_tolerance_m


def test_the_default_flight_is_solved_by_the_papers_method_too() -> None:
    for method in ("mpfm", "mpfm+global"):
        navigation = run("fig14_room", method)
        assert navigation.outcome == "reached" and navigation.replans >= 1


@pytest.mark.parametrize("name", PARTLY_UNKNOWN)
@pytest.mark.parametrize("method", METHODS)
def test_unknown_obstacles_are_sensed_and_cause_re_plans(name: str, method: Method) -> None:
    navigation = run(name, method)
    assert navigation.replans >= 1
    assert len(navigation.sensed) >= 1
    # Each re-plan starts where the agent was: on the flown path.
    assert set(navigation.replan_points) <= set(navigation.path)
    assert len(navigation.plans) == navigation.replans + 1


def test_the_unsolvable_room_is_no_path_without_flying() -> None:
    navigation = run("unsolvable", "mpfm+global")
    assert navigation.outcome == "no_path"
    assert navigation.path == (scenario("unsolvable").mission.start,)


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("method", METHODS)
def test_reached_is_reported_only_within_the_tolerance(name: str, method: Method) -> None:
    navigation = run(name, method)
    distance = np.hypot(*(np.array(navigation.path[-1]) - scenario(name).mission.goal))
    assert navigation.reached == (distance <= scenario(name).planner.goal_tolerance_m)
    assert navigation.min_clearance_m >= scenario(name).planner.safety_margin_m - 1e-9
