"""Finding 7 of issue 11: near obstacles the follower's speed leaves the vehicle room to stop
by itself (its link timeout, then eq. (1)'s dead time and decay: v (T_link + theta + tau)
fits inside the clearance)."""

from __future__ import annotations

import numpy as np
import pytest

from groundstation.control.plant import PlantParams
from groundstation.control.polyline import Polyline
from groundstation.control.speed_profile import (
    Clearance,
    SpeedProfile,
    sample_arcs_m,
    stopping_time_s,
)

# A straight 4 m leg passing an obstacle whose edge is 0.3 m from the path at x = 2 m.
LINE = Polyline([(0.0, 0.0), (4.0, 0.0)])
OBSTACLE_X_M, OBSTACLE_GAP_M = 2.0, 0.3


def _clearance(spacing_m: float) -> Clearance:
    arcs = sample_arcs_m(LINE, spacing_m)
    room = np.hypot(arcs - OBSTACLE_X_M, OBSTACLE_GAP_M)  # to the obstacle's nearest point
    return Clearance(tuple(arcs), tuple(room))


def test_stopping_time_is_the_link_timeout_plus_the_plants_lag() -> None:
    plant = PlantParams().x
    assert stopping_time_s(1.0, plant) == pytest.approx(1.0 + 0.1 + 1.05)


@pytest.mark.parametrize("spacing_m", [0.05, 0.5])
def test_the_speed_fits_the_stopping_distance_into_the_clearance(spacing_m: float) -> None:
    stop_s = stopping_time_s(1.0, PlantParams().x)
    clearance = _clearance(spacing_m)
    profile = SpeedProfile(LINE, 0.3, 0.5, 0.1, 0.2, clearance=clearance,
                           stopping_time_s=stop_s)
    for arc in np.linspace(0.0, LINE.length_m, 401):
        room = float(np.hypot(arc - OBSTACLE_X_M, OBSTACLE_GAP_M))
        assert profile.limit_at(float(arc)) * stop_s <= room + 1e-9
    # Beside the obstacle it is the stopping limit; far from it the cruise speed.
    assert profile.limit_at(OBSTACLE_X_M) * stop_s == pytest.approx(OBSTACLE_GAP_M,
                                                                    rel=0.2 if spacing_m > 0.1
                                                                    else 1e-6)
    free = SpeedProfile(LINE, 0.3, 0.5, 0.1, 0.2)
    assert profile.limit_at(0.0) == free.limit_at(0.0) == 0.3


def test_no_room_means_no_speed() -> None:
    inside = Clearance((0.0, LINE.length_m), (-0.1, -0.1))
    profile = SpeedProfile(LINE, 0.3, 0.5, 0.1, 0.2, clearance=inside, stopping_time_s=2.0)
    assert profile.limit_at(1.0) == 0.0
