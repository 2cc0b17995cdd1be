"""Eq. (7) and Fig. 12: the blend weight and the target vector, by hand."""

from __future__ import annotations

import pytest

from groundstation.config import FieldError
from groundstation.control.compensation import CompensationParams, blend_weight, compensate

PAPER = CompensationParams()  # L0 = 0.5 m, n = 4


@pytest.mark.parametrize(
    ("path_error_m", "expected"),
    [
        (0.0, 1.0),  # on the path: all Target_WP
        (0.25, 1.0 - 0.5**4),  # L0 / 2: 0.9375
        (0.4, 1.0 - 0.8**4),  # 0.5904
        (0.5, 0.0),  # L0: both branches give 0
        (0.6, 0.0),  # beyond L0: all Target_pathline
        (10.0, 0.0),
    ],
)
def test_blend_weight(path_error_m: float, expected: float) -> None:
    assert blend_weight(path_error_m, PAPER) == pytest.approx(expected, abs=1e-15)


def test_blend_weight_is_continuous_at_l0_and_follows_its_parameters() -> None:
    assert 0.0 < blend_weight(0.4999, PAPER) < 1e-3
    assert blend_weight(0.5, CompensationParams(threshold_m=1.0, exponent=2.0)) == 0.75
    with pytest.raises(FieldError, match="threshold_m"):
        CompensationParams(threshold_m=0.0)


def test_fig12_geometry_by_hand() -> None:
    # Previous waypoint (0, 0), next (2, 2); the drone at (1.0, 1.4), off the path.
    # Foot: (1, 1.4) projected on the 45-degree line: t = (1 + 1.4) / 2 = 1.2 -> (1.2, 1.2).
    # L = |(0.2, -0.2)| = 0.28284 m; lambda = 1 - (0.28284 / 0.5)^4 = 1 - 0.1024 = 0.8976.
    # Target_WP = (2, 2) - (1, 1.4) = (1.0, 0.6); Target_pathline = (0.2, -0.2).
    # Tar = 0.8976 (1.0, 0.6) + 0.1024 (0.2, -0.2) = (0.91808, 0.51808).
    got = compensate((1.0, 1.4), (0.0, 0.0), (2.0, 2.0), PAPER)
    assert got.foot_xy_m == pytest.approx((1.2, 1.2))
    assert got.path_error_m == pytest.approx(0.2828427, abs=1e-7)
    assert got.weight == pytest.approx(0.8976)
    assert got.target_wp_xy_m == pytest.approx((1.0, 0.6))
    assert got.target_pathline_xy_m == pytest.approx((0.2, -0.2))
    assert got.target_xy_m == pytest.approx((0.91808, 0.51808))


def test_far_from_the_path_the_target_points_straight_back() -> None:
    got = compensate((1.0, 1.0), (0.0, 0.0), (2.0, 0.0), PAPER)
    assert got.weight == 0.0
    assert got.target_xy_m == pytest.approx((0.0, -1.0))


def test_beyond_the_segment_the_foot_is_its_end() -> None:
    got = compensate((3.0, 0.1), (0.0, 0.0), (2.0, 0.0), PAPER)
    assert got.foot_xy_m == pytest.approx((2.0, 0.0))
    assert got.path_error_m == pytest.approx((1.0**2 + 0.1**2) ** 0.5)
    assert got.target_xy_m == pytest.approx((-1.0, -0.1))


def test_on_the_path_tar_is_the_vector_to_the_next_waypoint() -> None:
    got = compensate((0.5, 0.0), (0.0, 0.0), (2.0, 0.0), PAPER)
    assert got.weight == 1.0
    assert got.target_xy_m == pytest.approx((1.5, 0.0))
