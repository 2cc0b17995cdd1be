"""Exact point, segment and box geometry, checked against dense sampling."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from groundstation.planning.geometry import (
    box_distance,
    path_length_m,
    point_segment_distance,
    segment_box_distance,
    segments_meet_boxes,
    wall_distance,
)

coordinate = st.floats(-1.0, 4.0, allow_nan=False)
segment = st.tuples(coordinate, coordinate, coordinate, coordinate)
box = st.tuples(coordinate, coordinate, st.floats(0.01, 2.0), st.floats(0.01, 2.0)).map(
    lambda b: (b[0], b[1], b[0] + b[2], b[1] + b[3]))


def _sampled(seg: tuple[float, float, float, float], count: int = 4001) -> np.ndarray:
    t = np.linspace(0.0, 1.0, count)[:, None]
    samples: np.ndarray = np.array(seg[:2]) + t * (np.array(seg[2:]) - np.array(seg[:2]))
    return samples


def test_box_distance_is_zero_inside_and_euclidean_outside() -> None:
    boxes = np.array([[0.0, 0.0, 1.0, 2.0]])
    points = np.array([[0.5, 0.5], [2.0, 1.0], [4.0, 6.0], [-3.0, -4.0]])
    np.testing.assert_allclose(box_distance(points, boxes)[:, 0], [0.0, 1.0, 5.0, 5.0])


@settings(max_examples=150, deadline=None)
@given(segment, box)
def test_segment_box_distance_matches_dense_sampling(
    seg: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> None:
    boxes = np.array([b])
    exact = segment_box_distance(np.array([seg[:2]]), np.array([seg[2:]]), boxes)[0, 0]
    samples = _sampled(seg)
    sampled = box_distance(samples, boxes).min()
    spacing = float(np.hypot(seg[2] - seg[0], seg[3] - seg[1])) / 4000
    assert exact <= sampled + 1e-12
    assert exact >= sampled - spacing


@settings(max_examples=150, deadline=None)
@given(segment, box)
def test_segments_meet_boxes_agrees_with_sampling(
    seg: tuple[float, float, float, float], b: tuple[float, float, float, float]
) -> None:
    boxes = np.array([b])
    meets = bool(segments_meet_boxes(np.array([seg[:2]]), np.array([seg[2:]]), boxes)[0, 0])
    gap = segment_box_distance(np.array([seg[:2]]), np.array([seg[2:]]), boxes)[0, 0]
    closest = box_distance(_sampled(seg, 40001), boxes).min()
    if closest > 1e-9:  # clearly apart, or crossing: no rounding can flip the answer
        assert meets == (closest == 0.0) == (gap == 0.0)
    else:  # touching: a graze may round either way, and then the distance is ~0 anyway
        assert gap < 1e-9


def test_zero_length_segment_is_its_point() -> None:
    boxes = np.array([[0.0, 0.0, 1.0, 1.0]])
    a = np.array([[2.0, 0.5], [0.5, 0.5]])
    assert segment_box_distance(a, a, boxes)[:, 0].tolist() == [1.0, 0.0]
    assert point_segment_distance(np.array([[3.0, 0.5]]), a[:1], a[:1])[0, 0] == 1.0


def test_wall_distance_and_path_length() -> None:
    room = np.array([0.0, 0.0, 3.5, 3.5])
    np.testing.assert_allclose(wall_distance(np.array([[0.5, 1.0], [3.0, 3.4]]), room),
                               [0.5, 0.1])
    assert path_length_m(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 5.0]])) == 6.0
    assert path_length_m(np.array([[1.0, 1.0]])) == 0.0
