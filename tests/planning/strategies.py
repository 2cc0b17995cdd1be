"""Hypothesis strategies for small random maps, shared by the planning property tests."""

from __future__ import annotations

import numpy as np
from hypothesis import assume
from hypothesis import strategies as st

from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import PlannerParams
from groundstation.scenario import Obstacle, Room

PARAMS = PlannerParams()
ROOM = Room(0.0, 3.5, 0.0, 3.5)
coordinate = st.floats(0.0, 3.5, allow_nan=False)
inner_coordinate = st.floats(PARAMS.safety_margin_m, 3.5 - PARAMS.safety_margin_m)
size = st.floats(0.1, 1.0, allow_nan=False)
obstacle = st.builds(Obstacle, coordinate, coordinate, size, size)
point = st.tuples(coordinate, coordinate)


@st.composite
def workspaces(draw: st.DrawFn) -> Workspace:
    """A 3.5 m room with one to three random boxes, as the planner sees it."""
    boxes = draw(st.lists(obstacle, min_size=1, max_size=3))
    return Workspace.build(ROOM, boxes, PARAMS.safety_margin_m, PARAMS.obstacle_spacing_m)


@st.composite
def maps_with_free_points(draw: st.DrawFn, count: int) -> tuple[Workspace, list[np.ndarray]]:
    """A random workspace and `count` points in its free space (drawn until free, so that
    hypothesis does not have to filter whole examples)."""
    workspace = draw(workspaces())
    found: list[np.ndarray] = []
    for _ in range(40 * count):
        candidate = np.array([[draw(inner_coordinate), draw(inner_coordinate)]])
        if workspace.clearance(candidate)[0] >= 0.0:
            found.append(candidate)
            if len(found) == count:
                return workspace, found
    assume(False)
    raise AssertionError("unreachable")
