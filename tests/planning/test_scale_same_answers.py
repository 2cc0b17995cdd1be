"""The planner's speed-ups for big rooms (issue 18) give the answers it gave before them.

`before_answers.json` holds what the planner of commit 733a6f1 (before the spatial index
and the windowed grid) answered, per shipped scenario and method and per small random room:
the outcome, the re-plans and the flown length. Today's planner must give the same outcome
and a path at most 3 % longer. To record it again from a tree holding an older planner:

    PYTHONPATH=TREE python -m tests.planning.test_scale_same_answers > before_answers.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

from groundstation.planning.params import METHODS, PlannerParams
from groundstation.planning.replanning import navigate
from groundstation.planning.scenario_navigation import navigate_scenario
from groundstation.scenario import load_scenario
from tests.planning.random_rooms import OBSTACLES_PER_SIDE_M, SENSING_RANGE_M, random_room
from tests.planning.shipped import SCENARIOS

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
BEFORE = Path(__file__).with_name("before_answers.json")
# (side [m], seed, boxes): the table's small rooms, and 16 m rooms whose grid is big enough
# for the global layer's coarse corridor (`global_route.WHOLE_GRID_NODES`).
RANDOM_ROOMS = [(side, seed, OBSTACLES_PER_SIDE_M[side]) for side in (3.5, 7.0)
                for seed in range(5)] + [(16.0, seed, 65) for seed in range(2)]
LONGEST_RATIO = 1.03


def _answer(outcome: str, replans: int, length_m: float) -> dict[str, Any]:
    return {"outcome": outcome, "replans": replans, "length_m": length_m}


def shipped_answer(name: str, method: str) -> dict[str, Any]:
    navigation = navigate_scenario(load_scenario(CONFIGS / f"{name}.toml"), method)  # type: ignore[arg-type]
    return _answer(navigation.outcome, navigation.replans, navigation.path_length_m)


def random_answer(side_m: float, seed: int, boxes: int) -> dict[str, Any]:
    rr = random_room(side_m, seed, boxes)
    navigation = navigate(rr.room, rr.known, rr.unknown, rr.start, rr.goal, PlannerParams(),
                          SENSING_RANGE_M)
    return _answer(navigation.outcome, navigation.replans, navigation.path_length_m)


def answers() -> dict[str, dict[str, Any]]:
    shipped = {f"{name} {method}": shipped_answer(name, method)
               for name in SCENARIOS for method in METHODS}
    rooms = {f"random {side} {seed}": random_answer(side, seed, boxes)
             for side, seed, boxes in RANDOM_ROOMS}
    return shipped | rooms


def _check(key: str, now: dict[str, Any]) -> None:
    before = json.loads(BEFORE.read_text())[key]
    assert now["outcome"] == before["outcome"], key
    assert now["length_m"] <= LONGEST_RATIO * before["length_m"] + 1e-9, key


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("method", METHODS)
def test_shipped_rooms_answer_as_before(name: str, method: str) -> None:
    _check(f"{name} {method}", shipped_answer(name, method))


@pytest.mark.parametrize(("side_m", "seed", "boxes"), RANDOM_ROOMS)
def test_random_rooms_answer_as_before(side_m: float, seed: int, boxes: int) -> None:
    _check(f"random {side_m} {seed}", random_answer(side_m, seed, boxes))


if __name__ == "__main__":
    json.dump(answers(), sys.stdout, indent=1, sort_keys=True)
    print()
