"""Room geometry: signed distances, nearest surfaces, ray casts, moving boxes, vehicles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.scenario import MovingObstacle
from sim_bridge.world import Box, Disc, World, moving_box


def _world() -> World:
    return World(Box(0.0, 0.0, 4.0, 3.0), (Box(1.0, 1.0, 2.0, 2.0),), (False,))


def test_signed_distance_outside_inside_and_at_corners() -> None:
    box = Box(1.0, 1.0, 2.0, 2.0)
    assert box.signed_distance_m(0.5, 1.5) == pytest.approx(0.5)
    assert box.signed_distance_m(0.0, 0.0) == pytest.approx(math.sqrt(2))
    assert box.signed_distance_m(1.1, 1.5) == pytest.approx(-0.1)
    assert box.signed_distance_m(2.0, 1.5) == 0.0


def test_wall_distances_are_signed() -> None:
    world = _world()
    assert world.wall_distances_m(0.2, 2.5) == pytest.approx((0.2, 3.8, 2.5, 0.5))
    assert world.wall_distances_m(-0.1, 1.0)[0] == pytest.approx(-0.1)  # beyond the wall


def _ray(world: World, x: float, y: float, bearing: float, *, walls: bool) -> float:
    return float(world.ray_distances_m(x, y, np.array([bearing]), walls=walls)[0])


def test_rays_hit_faces_walls_or_nothing() -> None:
    world = _world()
    assert _ray(world, 0.5, 1.5, 0.0, walls=False) == pytest.approx(0.5)
    assert _ray(world, 0.5, 1.5, math.pi, walls=True) == pytest.approx(0.5)
    assert _ray(world, 0.5, 1.5, math.pi, walls=False) == math.inf
    assert _ray(world, 0.5, 1.5, math.pi / 2, walls=True) == pytest.approx(1.5)  # parallel
    assert _ray(world, 0.5, 0.5, math.pi / 4, walls=False) == pytest.approx(math.sqrt(2) * 0.5)
    assert _ray(world, 1.5, 1.5, 1.0, walls=False) == 0.0  # inside the box
    assert _ray(world, 5.0, 1.5, 1.0, walls=True) == 0.0  # outside the room


def test_many_rays_at_once_match_one_at_a_time() -> None:
    world = _world()
    bearings = np.linspace(-math.pi, math.pi, 73)
    together = world.ray_distances_m(0.7, 2.2, bearings, walls=True)
    assert together.tolist() == [_ray(world, 0.7, 2.2, b, walls=True) for b in bearings]
    assert np.all(np.isfinite(together)) and np.all(together > 0)


def test_a_moving_box_waits_walks_turns_corners_and_stops_or_loops() -> None:
    # An L of 2 m + 1 m at 0.5 m/s from t = 1 s: the corner at 5 s, the end at 7 s.
    once = MovingObstacle(((0.0, 0.0), (2.0, 0.0), (2.0, 1.0)), 0.2, 0.4, 0.5, start_s=1.0)
    looping = MovingObstacle(once.path, 0.2, 0.4, 0.5, loop=True, start_s=1.0)

    def centre(m: MovingObstacle, t_s: float) -> tuple[float, float]:
        b = moving_box(m, t_s)
        assert (b.x_max_m - b.x_min_m, b.y_max_m - b.y_min_m) == pytest.approx((0.2, 0.4))
        return ((b.x_min_m + b.x_max_m) / 2, (b.y_min_m + b.y_max_m) / 2)

    assert centre(once, 0.0) == pytest.approx((0.0, 0.0))  # not yet off
    assert centre(once, 3.0) == pytest.approx((1.0, 0.0))
    assert centre(once, 6.0) == pytest.approx((2.0, 0.5))  # round the corner
    assert centre(once, 60.0) == pytest.approx((2.0, 1.0))  # once: stays at the end
    # Looping: the closing leg (2, 1) -> (0, 0) is sqrt(5) m, the lap 3 + sqrt(5) m.
    lap_s = (3.0 + math.sqrt(5.0)) / 0.5
    assert centre(looping, 1.0 + lap_s + 2.0) == pytest.approx((1.0, 0.0))


def test_rays_meet_the_other_airborne_vehicles_but_not_the_viewer() -> None:
    world = World(Box(0.0, 0.0, 4.0, 3.0), (), ())
    world.place_vehicle("me", Disc(0.5, 0.5, 0.2, True))
    world.place_vehicle("ahead", Disc(2.5, 0.5, 0.25, True))
    world.place_vehicle("landed", Disc(1.5, 0.5, 0.2, False))  # on the floor: below the rays
    hits = world.ray_distances_m(0.5, 0.5, np.array([0.0, math.pi / 2]), walls=False,
                                 viewer="me")
    assert hits.tolist() == pytest.approx([2.0 - 0.25, math.inf])
    inside = world.ray_distances_m(2.5, 0.6, np.array([0.0]), walls=False, viewer="me")
    assert inside.tolist() == [0.0]
