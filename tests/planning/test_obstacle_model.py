"""Point-obstacle decomposition, safety regions and the free-space tests of the Workspace."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings

from groundstation.planning.geometry import box_distance, segment_box_distance, wall_distance
from groundstation.planning.obstacle_model import Workspace, outline_points, symmetric_samples
from groundstation.scenario import Obstacle, Room
from tests.planning.strategies import PARAMS, point, workspaces


def test_samples_are_exact_mirror_pairs_within_the_spacing() -> None:
    samples = symmetric_samples(1.75, 0.5, 0.1)
    offsets = samples - 1.75
    assert samples[0] == 1.25 and samples[-1] == 2.25
    assert np.all(np.diff(samples) <= 0.1 + 1e-12)
    # Mirror pairs up to the rounding of adding the centre (an ulp), with no remainder left
    # at one end as a walk from one corner at a fixed spacing would leave.
    np.testing.assert_allclose(offsets, -offsets[::-1], rtol=0.0, atol=1e-15)


def test_outline_points_lie_on_the_outline_once_each_corner_included() -> None:
    box = np.array([1.0, 2.0, 1.5, 3.0])
    points = outline_points(box, 0.1)
    on_x_side = np.isclose(points[:, 0], 1.0) | np.isclose(points[:, 0], 1.5)
    on_y_side = np.isclose(points[:, 1], 2.0) | np.isclose(points[:, 1], 3.0)
    assert np.all(on_x_side | on_y_side)
    assert len(np.unique(points.round(9), axis=0)) == len(points)
    for corner in ([1.0, 2.0], [1.5, 2.0], [1.5, 3.0], [1.0, 3.0]):
        assert np.any(np.all(np.isclose(points, corner), axis=1))
    # 5 intervals along x (0.5 m), 10 along y (1.0 m): 2 * 6 + 2 * 9 points.
    assert len(points) == 30


def test_a_symmetric_map_has_a_symmetric_decomposition() -> None:
    room = Room(0.0, 3.5, 0.0, 3.5)
    workspace = Workspace.build(room, [Obstacle(1.5, 1.25, 0.5, 1.0)], 0.25, 0.1)
    mirrored = workspace.points * [1.0, -1.0] + [0.0, 3.5]
    as_set = {tuple(p) for p in workspace.points.round(12)}
    assert as_set == {tuple(p) for p in mirrored.round(12)}


@settings(max_examples=60, deadline=None)
@given(workspaces(), point)
def test_clearance_is_the_distance_beyond_the_margin(workspace: Workspace,
                                                     q: tuple[float, float]) -> None:
    at = np.array([q])
    expected = min(float(wall_distance(at, workspace.room)[0]),
                   float(box_distance(at, workspace.boxes).min())) - workspace.margin_m
    assert np.isclose(workspace.clearance(at)[0], expected)


@settings(max_examples=60, deadline=None)
@given(workspaces(), point, point)
def test_the_free_mask_of_any_window_is_the_clearance_test_at_its_nodes(
        workspace: Workspace, a: tuple[float, float], b: tuple[float, float]) -> None:
    # A window of the room's grid, as a re-plan in a big room works one out: boxes wholly
    # outside it are skipped, and must not change a node.
    low, high = np.minimum(a, b), np.maximum(a, b)
    xs = np.arange(low[0], high[0] + 0.05, 0.05)
    ys = np.arange(low[1], high[1] + 0.05, 0.05)
    extra = 0.05
    free = workspace.free_on_grid(xs, ys, extra)
    nodes = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    expected = workspace.clearance(nodes, extra) >= 0.0
    assert np.array_equal(free.ravel(), expected)


@settings(max_examples=80, deadline=None)
@given(workspaces(), point, point)
def test_segments_clear_is_exact(workspace: Workspace, a: tuple[float, float],
                                 b: tuple[float, float]) -> None:
    start, end = np.array([a]), np.array([b])
    extra = 0.05
    clear = bool(workspace.segments_clear(start, end, extra)[0])
    reach = workspace.margin_m + extra
    inner = workspace.room + np.array([reach, reach, -reach, -reach])
    inside = all(inner[0] <= p[0] <= inner[2] and inner[1] <= p[1] <= inner[3] for p in (a, b))
    gap = float(segment_box_distance(start, end, workspace.boxes).min())
    assert clear == (inside and gap >= reach)


@settings(max_examples=80, deadline=None)
@given(workspaces(), point)
def test_step_collides_agrees_with_the_exact_test(workspace: Workspace,
                                                  a: tuple[float, float]) -> None:
    start = np.array(a)
    for angle in np.linspace(0.0, 2 * np.pi, 8, endpoint=False):
        end = start + PARAMS.step_m * np.array([np.cos(angle), np.sin(angle)])
        clearances = workspace.clearance(np.stack([start, end]))
        fast = workspace.step_collides(start, end, float(clearances[0]), float(clearances[1]))
        exact = not bool(workspace.segments_clear(start[None, :], end[None, :])[0])
        assert fast == exact


def test_raw_clearance_counts_walls_and_obstacles() -> None:
    room = Room(0.0, 3.5, 0.0, 3.5)
    workspace = Workspace.build(room, [Obstacle(1.0, 1.0, 1.0, 1.0)], 0.25, 0.1)
    # Passes 0.3 m below the box's bottom-left corner at its closest.
    path = np.array([[0.5, 0.7], [1.5, 0.7]])
    assert np.isclose(workspace.raw_clearance(path), 0.3)
    assert np.isclose(workspace.raw_clearance(np.array([[0.2, 3.0]])), 0.2)


def test_a_flight_from_inside_a_box_s_region_leaves_it_only_going_away_into_free_space(
        ) -> None:
    workspace = Workspace.build(Room(0.0, 4.0, 0.0, 4.0),
                                [Obstacle(1.0, 1.0, 0.5, 0.5), Obstacle(2.5, 1.0, 0.5, 0.5)],
                                0.25, 0.1)
    at = np.array([1.25, 1.6])  # 0.1 m above the first box: inside its safety region
    assert workspace.clearance(at[None, :])[0] < 0.0
    assert workspace.leaves_clear(at, np.array([1.25, 2.2]))  # straight away, into the free
    assert not workspace.leaves_clear(at, np.array([1.25, 1.7]))  # still inside the region
    assert not workspace.leaves_clear(at, np.array([0.6, 1.45]))  # nearer first: no
    assert not workspace.leaves_clear(at, np.array([3.4, 1.75]))  # past the second, too near
    assert not workspace.leaves_clear(np.array([1.25, 1.25]), np.array([1.25, 2.2]))  # in it
    near_wall = Workspace.build(Room(0.0, 4.0, 0.0, 4.0), [Obstacle(0.1, 1.0, 0.5, 0.5)],
                                0.25, 0.1)
    assert not near_wall.leaves_clear(np.array([0.2, 1.6]), np.array([0.2, 2.2]))
