"""The global layer: a complete route over the inflated map, or a quick `no_path`."""

from __future__ import annotations

import numpy as np

from groundstation.planning.global_route import Grid, global_route
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import PlannerParams
from groundstation.scenario import Obstacle, Room

ROOM = Room(0.0, 3.5, 0.0, 3.5)
PARAMS = PlannerParams()


def _workspace(*boxes: Obstacle) -> Workspace:
    return Workspace.build(ROOM, boxes, PARAMS.safety_margin_m, PARAMS.obstacle_spacing_m)


def test_clear_line_of_sight_is_the_route() -> None:
    route = global_route(_workspace(), np.array([0.5, 0.5]), np.array([3.0, 3.0]), PARAMS)
    assert route is not None
    np.testing.assert_array_equal(route.vertices, [[0.5, 0.5], [3.0, 3.0]])


def test_route_around_a_wall_is_collision_free_and_shorter_than_the_grid_path() -> None:
    workspace = _workspace(Obstacle(1.6, 0.0, 0.3, 2.5))
    start, goal = np.array([0.5, 0.5]), np.array([3.0, 0.5])
    route = global_route(workspace, start, goal, PARAMS)
    assert route is not None
    vertices = route.vertices
    np.testing.assert_array_equal(vertices[0], start)
    np.testing.assert_array_equal(vertices[-1], goal)
    assert np.all(workspace.segments_clear(vertices[:-1], vertices[1:]))
    length = float(np.hypot(*np.diff(vertices, axis=0).T).sum())
    assert length <= route.grid_length_m + 1e-9
    # Over the wall's end: it must climb above y = 2.5 + margin.
    assert vertices[:, 1].max() >= 2.5 + PARAMS.safety_margin_m


def test_grid_nodes_keep_the_route_clearance() -> None:
    workspace = _workspace(Obstacle(1.0, 1.0, 1.0, 0.5))
    grid = Grid.over(workspace, PARAMS)
    free = grid.positions[grid.free]
    assert np.all(workspace.clearance(free) >= PARAMS.route_clearance_m - 1e-12)
    assert grid.free.sum() > 0.5 * grid.free.size


def test_a_door_narrower_than_the_drone_has_no_route() -> None:
    workspace = _workspace(Obstacle(1.6, 0.0, 0.3, 1.55), Obstacle(1.6, 1.95, 0.3, 1.55))
    assert global_route(workspace, np.array([0.5, 0.6]), np.array([3.0, 2.9]), PARAMS) is None
    wide = _workspace(Obstacle(1.6, 0.0, 0.3, 1.3), Obstacle(1.6, 2.2, 0.3, 1.3))
    assert global_route(wide, np.array([0.5, 0.6]), np.array([3.0, 2.9]), PARAMS) is not None
