"""Room geometry: signed distances, nearest surfaces, ray casts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_bridge.world import Box, World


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
