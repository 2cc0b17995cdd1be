"""Re-plans that repair the previous plan (`route_repair`) answer as plans from scratch do."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.planning.geometry import boxes_array
from groundstation.planning.global_route import START, Grid, _grid_path
from groundstation.planning.params import PlannerParams
from groundstation.planning.planner import PlanResult, plan_path
from groundstation.planning.replanning import navigate
from groundstation.planning.route_repair import DETOUR_M, _shadow, repair_search
from groundstation.scenario import Obstacle, Room
from tests.planning.random_rooms import SENSING_RANGE_M, RandomRoom, random_room

PARAMS = PlannerParams()


def _replans(rr: RandomRoom) -> list[tuple[PlanResult, list[Obstacle], tuple[float, float]]]:
    """Each re-plan of the room's flight: the plan it replaced, the boxes known, the start."""
    navigation = navigate(rr.room, rr.known, rr.unknown, rr.start, rr.goal, PARAMS,
                          SENSING_RANGE_M)
    found, index = [], 0
    for k, point in enumerate(navigation.replan_points):
        index = navigation.path.index(point, index)
        seen = [o for o in rr.unknown
                if min(o.distance_m(p) for p in navigation.path[:index + 1]) <= SENSING_RANGE_M]
        found.append((navigation.plans[k], [*rr.known, *seen], point))
    return found


# Rooms under `global_route.WHOLE_GRID_NODES`, so both searches run over the whole grid.
@pytest.mark.parametrize(("side_m", "seed", "boxes"), [(7.0, 0, 20), (10.0, 1, 35),
                                                       (10.0, 5, 35)])
def test_a_repaired_search_finds_the_grid_distance_of_a_search_from_scratch(
        side_m: float, seed: int, boxes: int) -> None:
    rr = random_room(side_m, seed, boxes)
    replans = _replans(rr)
    assert replans
    for previous, known, start in replans:
        repaired = plan_path(rr.room, known, start, rr.goal, PARAMS, previous=previous)
        scratch = plan_path(rr.room, known, start, rr.goal, PARAMS)
        assert repaired.memory is not None  # it was repaired, and can be again
        assert repaired.outcome == scratch.outcome
        assert repaired.grid_length_m == pytest.approx(scratch.grid_length_m, abs=1e-9)
        assert repaired.path_length_m <= 1.03 * scratch.path_length_m
        steps = np.diff(np.array(repaired.waypoints), axis=0)
        assert np.hypot(steps[:, 0], steps[:, 1]).max() <= PARAMS.step_m + 1e-9


def test_a_repaired_plan_finishes_along_the_previous_path_away_from_the_new_box() -> None:
    rejoined, replans = 0, 0
    for rr in (random_room(10.0, 1, 35), random_room(10.0, 5, 35)):
        for previous, known, start in _replans(rr):
            repaired = plan_path(rr.room, known, start, rr.goal, PARAMS, previous=previous)
            rejoined += repaired.waypoints[-3:] == previous.waypoints[-3:]
            replans += 1
    assert rejoined >= replans // 2


def test_a_plan_whose_obstacles_are_not_all_kept_is_planned_from_scratch() -> None:
    rr = random_room(7.0, 0, 20)
    previous, known, start = _replans(rr)[0]
    fewer = known[1:]
    again = plan_path(rr.room, fewer, start, rr.goal, PARAMS, previous=previous)
    assert again == plan_path(rr.room, fewer, start, rr.goal, PARAMS)


def test_the_memory_a_plan_hands_on_cannot_be_written() -> None:
    rr = random_room(7.0, 0, 20)
    plan = plan_path(rr.room, rr.known, rr.start, rr.goal, PARAMS)
    assert plan.memory is not None
    search = plan.memory.search
    for array in (search.distance, search.predecessor, search.searched, search.grid_nodes,
                  search.search_of, plan.memory.workspace.boxes, plan.memory.workspace.points):
        with pytest.raises(ValueError):
            array.flat[0] = array.flat[0]


def test_a_repair_whose_coarse_path_leaves_the_corridor_grows_it_instead_of_starting_over(
        ) -> None:
    grown = 0
    for seed in (1, 2):  # 28 m rooms searched in a corridor, where a detour leaves it
        rr = random_room(28.0, seed)
        for previous, known, start in _replans(rr):
            repaired = plan_path(rr.room, known, start, rr.goal, PARAMS, previous=previous)
            assert previous.memory is not None and repaired.memory is not None
            before, after = previous.memory.search.guide, repaired.memory.search.guide
            assert before is not None and after is not None
            if after.corridor.sum() == before.corridor.sum():
                continue
            grown += 1
            assert np.all(after.corridor[before.corridor])  # it only grows
            scratch = plan_path(rr.room, known, start, rr.goal, PARAMS)
            assert repaired.outcome == scratch.outcome == "reached"
            assert repaired.grid_length_m <= scratch.grid_length_m + 1e-9
            assert repaired.path_length_m <= 1.03 * scratch.path_length_m
    assert grown


@pytest.mark.parametrize(("side_m", "seed", "boxes"), [(7.0, 0, 20), (10.0, 5, 35)])
def test_after_each_repair_settled_nodes_are_exact_and_stale_ones_bound_from_below(
        side_m: float, seed: int, boxes: int) -> None:
    rr = random_room(side_m, seed, boxes)
    stale = 0
    for previous, known, start in _replans(rr):
        repaired = plan_path(rr.room, known, start, rr.goal, PARAMS, previous=previous)
        assert repaired.memory is not None
        search = repaired.memory.search
        # A search from scratch over the same grid nodes. Its nodes whose way to the goal
        # runs through the start (two links to it) are left out: a repair only gives the
        # start's own links to the nodes it settles.
        found = _grid_path(repaired.memory.workspace, Grid(search.positions, search.searched),
                           np.array(start), np.array(rr.goal), PARAMS)
        assert found is not None
        scratch = found[0]
        via_start = np.zeros(len(scratch.distance), dtype=bool)
        via_start[_shadow(scratch, np.array([START]))] = True
        nodes = np.arange(2, len(search.distance))
        nodes = nodes[search.searched.ravel()[search.grid_nodes[nodes - 2]]]
        theirs = scratch.search_of[search.grid_nodes[nodes - 2]]
        nodes, theirs = nodes[~via_start[theirs]], theirs[~via_start[theirs]]
        exact, mine = scratch.distance[theirs], search.distance[nodes]
        settled = ~search.stale[nodes]
        np.testing.assert_allclose(mine[settled], exact[settled], rtol=0.0, atol=1e-9)
        assert np.all(mine[~settled] <= exact[~settled] + 1e-9)
        stale += int((~settled).sum())
    assert stale  # some nodes were left beyond a first pass's limit


def test_a_box_that_closes_the_way_makes_the_repair_search_past_its_first_limit() -> None:
    room = Room(0.0, 8.0, 0.0, 8.0)
    # A wall across the room with a door on the short way and another far up.
    wall = [Obstacle(3.8, 0.0, 0.4, 3.5), Obstacle(3.8, 4.5, 0.4, 2.5)]
    plug = Obstacle(3.8, 3.5, 0.4, 1.0)
    start, goal = (1.0, 1.0), (7.0, 1.0)
    first = plan_path(room, wall, start, goal, PARAMS)
    assert first.memory is not None
    new_boxes = boxes_array([plug])
    found = repair_search(first.memory.search, first.memory.workspace.adding(new_boxes),
                          new_boxes, np.array(start), np.array(goal), PARAMS)
    assert found is not None
    repaired, _ = found
    scratch = plan_path(room, [*wall, plug], start, goal, PARAMS)
    assert scratch.reached
    assert repaired.distance[START] == pytest.approx(scratch.grid_length_m, abs=1e-9)
    assert repaired.distance[START] > first.grid_length_m + DETOUR_M
