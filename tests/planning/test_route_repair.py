"""Re-plans that repair the previous plan (`route_repair`) answer as plans from scratch do."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.planning.params import PlannerParams
from groundstation.planning.planner import PlanResult, plan_path
from groundstation.planning.replanning import navigate
from groundstation.scenario import Obstacle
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
