"""The navigator: paths end on the goal, a sensed box in the corridor blocks, goals are
checked against the room and the safety regions."""

from __future__ import annotations

from groundstation.flight.navigator import Navigator, touched_unknown
from groundstation.flight.obstacle_map import Box, ObstacleMapParams
from groundstation.planning.params import PlannerParams
from groundstation.scenario import load_scenario
from groundstation.types import RangeReading
from tests.support.paths import CONFIGS


def navigator() -> Navigator:
    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    return Navigator(scenario, scenario.planner, ObstacleMapParams(min_hits=1))


def test_a_plan_starts_here_and_ends_on_the_goal() -> None:
    nav = navigator()
    path = nav.plan((0.5, 0.5), 1.0, "plan")
    assert path is not None and nav.path is path
    assert (path.revision, path.reason, path.time_s) == (1, "plan", 1.0)
    assert path.waypoints[0] == (0.5, 0.5) and path.waypoints[-1] == (3.0, 3.0)
    assert nav.last_plan is not None and nav.last_plan.reached


def test_a_sensed_box_in_the_corridor_blocks_the_rest_of_the_path_only() -> None:
    nav = navigator()
    path = nav.plan((0.5, 0.5), 0.0, "plan")
    assert path is not None and not nav.blocked(0)
    # The unknown box on the diagonal, seen from the start looking along +x+y.
    sweep = RangeReading(time_s=0.0, bearings_rad=(0.0,), distances_m=(1.6,),
                         clear_bearings_rad=(), min_range_m=0.05, max_range_m=2.0,
                         sector_width_rad=0.1)
    assert nav.sense((0.5, 0.5, 0.785398), sweep)
    assert nav.sensed and nav.blocked(0)
    assert not nav.blocked(len(path.waypoints) - 1)  # the last stretch is past it
    assert touched_unknown(nav.scenario, nav.sensed, 0.1) == (3,)
    assert nav.sensed_unknown() == (3,)
    replanned = nav.plan((0.6, 0.6), 2.0, "replan")
    assert replanned is not None and replanned.revision == 2 and not nav.blocked(0)


def test_goals_outside_the_room_or_in_a_safety_region_are_refused() -> None:
    nav = navigator()
    assert nav.goal_problem(2.0, 2.5) is None
    assert "outside the room" in (nav.goal_problem(3.6, 1.0) or "")
    assert "safety margin" in (nav.goal_problem(3.4, 1.0) or "")  # the wall's band
    assert "safety margin" in (nav.goal_problem(2.6, 0.7) or "")  # a known obstacle
    assert "finite" in (nav.goal_problem(float("nan"), 1.0) or "")
    nav.sensed = (Box(1.0, 1.0, 0.2, 0.2),)
    assert "safety margin" in (nav.goal_problem(1.1, 1.35) or "")


def test_no_route_is_no_path() -> None:
    scenario = load_scenario(CONFIGS / "unsolvable.toml")
    nav = Navigator(scenario, PlannerParams(), ObstacleMapParams())
    assert nav.plan(scenario.mission.start, 0.0, "plan") is None
    assert nav.last_plan is not None and nav.last_plan.outcome == "no_path"
    assert nav.paths == []


def test_what_is_blocked_ahead_counts_only_the_lead_along_the_path() -> None:
    nav = navigator()
    path = nav.plan((0.5, 0.5), 0.0, "plan")
    assert path is not None
    nav.sensed = (Box(1.63, 1.63, 0.2, 0.2),)  # on the diagonal, about 1.6 m on
    assert nav.blocked(0)
    assert not nav.blocked_ahead((0.5, 0.5), 0, 0.5)  # clear for the first 0.5 m
    assert nav.blocked_ahead((0.5, 0.5), 0, 2.0)
    assert nav.blocked_ahead((1.2, 1.2), 10, 0.5)  # from nearer (past waypoint 10): into it
