"""The path value and its file, the polyline geometry, and the speed profile."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from groundstation.config import FieldError
from groundstation.control.path import WaypointPath, load_path
from groundstation.control.polyline import Polyline
from groundstation.control.speed_profile import SpeedProfile, bend_angle_rad
from groundstation.errors import ConfigError

L_SHAPE = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 1.0)]


def test_polyline_merges_duplicates_and_measures_arc_length() -> None:
    line = Polyline(L_SHAPE)
    assert line.vertices.tolist() == [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]
    assert line.waypoint_indices.tolist() == [0, 1, 3]
    assert line.length_m == 2.0
    assert line.point_at(1.5).tolist() == [1.0, 0.5]
    assert line.point_at(-1.0).tolist() == [0.0, 0.0]
    assert line.point_at(9.0).tolist() == [1.0, 1.0]
    assert line.direction_at(0.5).tolist() == [1.0, 0.0]
    assert line.direction_at(1.0).tolist() == [0.0, 1.0]  # a vertex belongs to the next leg
    assert line.direction_at(2.0).tolist() == [0.0, 1.0]


def test_projection_stays_in_its_window() -> None:
    # A hairpin: the way back passes 0.3 m from the way out.
    line = Polyline([(0.0, 0.0), (2.0, 0.0), (2.0, 0.3), (0.0, 0.3)])
    point = np.array([1.0, 0.1])
    anywhere = line.project(point, 0.0, line.length_m)
    assert anywhere.segment == 0 and anywhere.distance_m == pytest.approx(0.1)
    assert anywhere.arc_m == pytest.approx(1.0)
    later = line.project(point, 2.3, line.length_m)
    assert later.segment == 2 and later.distance_m == pytest.approx(0.2)
    assert later.arc_m == pytest.approx(3.3)
    assert later.foot_xy.tolist() == pytest.approx([1.0, 0.3])


def test_points_at_are_point_at_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    line = Polyline([tuple(p) for p in np.cumsum(rng.uniform(-0.2, 0.3, (40, 2)), axis=0)])
    arcs = np.concatenate([[-1.0, 0.0, line.length_m, line.length_m + 1.0], line.arc_m,
                           rng.uniform(0.0, line.length_m, 200)])
    assert line.points_at(arcs).tolist() == [line.point_at(float(a)).tolist() for a in arcs]
    assert Polyline([(1.0, 2.0)]).points_at(np.array([0.0, 3.0])).tolist() == [[1.0, 2.0]] * 2


def test_distances_to_the_whole_path() -> None:
    line = Polyline(L_SHAPE)
    points = np.array([[0.5, 0.2], [1.3, 0.5], [2.0, -1.0], [-1.0, 0.0]])
    expected = [0.2, 0.3, math.hypot(1.0, 1.0), 1.0]
    assert line.distances_m(points) == pytest.approx(expected)


def _profile(waypoints: list[tuple[float, float]]) -> SpeedProfile:
    return SpeedProfile(Polyline(waypoints), 0.3, 0.5, 0.1, 0.2)


def test_speed_is_capped_at_a_bend_by_the_velocity_step() -> None:
    profile = _profile([(0.0, 0.0), (2.0, 0.0), (2.0, 2.0)])
    # 90 degrees: v = 0.1 / (2 sin 45 deg) = 0.070711 m/s at the corner.
    assert profile.limit_at(2.0) == pytest.approx(0.1 / math.sqrt(2.0))
    # 0.05 m before it: sqrt(0.070711^2 + 2 * 0.5 * 0.05) = 0.234521 m/s.
    assert profile.limit_at(1.95) == pytest.approx(math.sqrt(0.005 + 0.05))
    assert profile.limit_at(1.0) == 0.3  # cruise
    # Before the goal: sqrt(2 a d), d = 0.04 m -> 0.2 m/s; at the goal 0.
    assert profile.limit_at(3.96) == pytest.approx(0.2)
    assert profile.limit_at(4.0) == 0.0


def test_a_dense_corner_counts_like_a_sharp_one() -> None:
    sparse = Polyline([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)])
    steps = np.linspace(0.0, 1.0, 21)
    dense = Polyline([(s, 0.0) for s in steps] + [(1.0, s) for s in steps[1:]])
    assert bend_angle_rad(sparse, 1, 0.2) == pytest.approx(math.pi / 2)
    assert bend_angle_rad(dense, 20, 0.2) == pytest.approx(math.pi / 2)
    assert bend_angle_rad(dense, 10, 0.2) == pytest.approx(0.0, abs=1e-12)
    # A gentle 20-degree turn: 0.1 / (2 sin 10 deg) = 0.28794 m/s.
    turn = math.radians(20.0)
    gentle = _profile([(0.0, 0.0), (1.0, 0.0), (1.0 + math.cos(turn), math.sin(turn))])
    assert gentle.limit_at(1.0) == pytest.approx(0.1 / (2 * math.sin(turn / 2)))


def test_path_files_load(configs_dir: Path) -> None:
    square = load_path(configs_dir / "paths" / "square.toml")
    assert square.waypoints[0] == (0.75, 0.75) and square.waypoints[-1] == (0.75, 0.75)
    assert len(square.waypoints) == 5
    assert (square.altitude_m, square.speed_mps) == (1.2, 0.3)
    fig14 = load_path(configs_dir / "paths" / "fig14_path.toml")
    line = Polyline(fig14.waypoints)
    assert line.length_m == pytest.approx(4.6504, abs=1e-3)
    assert (fig14.waypoints[0], fig14.waypoints[-1]) == ((0.5, 0.5), (3.0, 3.0))
    inside = np.array(fig14.waypoints)
    assert inside.min() >= 0.25 and inside.max() <= 3.25  # 0.25 m from the walls


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("waypoints = [[0, 0]]\n", r"no \[path\] table"),
        ("[path]\nwaypoints = [[0, 0, 1]]\n", r"'path\.waypoints\[0\]': expected 2 items"),
        ("[path]\nwaypoints = []\n", r"\[path\] waypoints: needs at least one"),
        ("[path]\nwaypoints = [[0, 0]]\nspeed_mps = -1\n", r"\[path\] speed_mps: must be positive"),
        ("[path]\nwaypoints = [[0, 0]]\nspeed = 1\n", r"\[path\] unknown key 'speed'"),
    ],
)
def test_bad_path_files_are_named(tmp_path: Path, text: str, message: str) -> None:
    file = tmp_path / "bad.toml"
    file.write_text(text)
    with pytest.raises(ConfigError, match=rf"bad\.toml: .*{message}"):
        load_path(file)


def test_a_path_built_in_code_is_checked() -> None:
    with pytest.raises(FieldError, match=r"waypoints\[1\]"):
        WaypointPath(waypoints=((0.0, 0.0), (math.nan, 1.0)))


def test_joining_a_closed_loop_takes_its_start_not_its_end() -> None:
    loop = Polyline([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.0, 0.0)])
    near_start = loop.project_earliest(np.array([0.02, -0.01]), 0.1)
    assert near_start.segment == 0 and near_start.arc_m == pytest.approx(0.02)
    # Slightly nearer the closing leg than the first one, still joined at the start.
    assert loop.project_earliest(np.array([-0.01, 0.03]), 0.1).segment == 0
    halfway = loop.project_earliest(np.array([1.05, 0.5]), 0.1)
    assert halfway.segment == 1 and halfway.arc_m == pytest.approx(1.5)
