"""The path follower's rules, one tick at a time: frames, eq. (7), arrival, bad input."""

from __future__ import annotations

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from groundstation.control.follower import PathFollower
from groundstation.control.params import ControlParams, FollowerParams
from groundstation.control.path import WaypointPath

EAST = WaypointPath(waypoints=((0.0, 0.0), (2.0, 0.0), (2.0, 2.0)), altitude_m=1.0)
PARAMS = ControlParams()


def test_starts_along_the_path_in_the_body_frame() -> None:
    follower = PathFollower(EAST, PARAMS)
    command, status = follower.update((0.0, 0.0), 0.0, (0.0, 0.0), 1.0)
    assert command.forward > 0.0 and command.left == pytest.approx(0.0, abs=1e-12)
    assert command.up == pytest.approx(0.0) and command.yaw_ccw == pytest.approx(0.0)
    assert (status.previous_waypoint, status.next_waypoint) == (0, 1)
    assert status.path_error_m == 0.0 and status.blend_weight == 1.0
    assert status.reference_speed_mps == pytest.approx(0.5 / 15.0)  # a dt from rest
    assert status.inputs_finite and not status.arrived


def test_room_frame_command_is_rotated_into_the_body_frame() -> None:
    # Facing +y (yaw 90 deg) on a path going +x: the way to go is to the drone's right.
    follower = PathFollower(EAST, ControlParams(follower=FollowerParams(yaw_mode="hold")))
    command, _ = follower.update((0.0, 0.0), math.pi / 2, (0.0, 0.0), 1.0)
    assert command.left < 0.0
    assert command.forward == pytest.approx(0.0, abs=1e-12)
    assert command.yaw_ccw == pytest.approx(0.0)  # holding the heading it had


def test_path_mode_turns_towards_the_path_heading() -> None:
    follower = PathFollower(EAST, PARAMS)
    command, status = follower.update((0.0, 0.0), math.pi / 2, (0.0, 0.0), 1.0)
    assert status.yaw_reference_rad == 0.0
    # Heading error -90 deg: C_yaw = 1 asks -1.57, rate-limited to 4/s * 1/15 on the first tick.
    assert command.yaw_ccw == pytest.approx(-4.0 / 15.0)


def test_off_the_path_tar_goes_back_and_the_reference_waits() -> None:
    follower = PathFollower(EAST, PARAMS)
    follower.update((0.5, 0.0), 0.0, (0.0, 0.0), 1.0)
    command, status = follower.update((0.5, -0.8), 0.0, (0.0, 0.0), 1.0)
    assert status.path_error_m == pytest.approx(0.8)
    assert status.blend_weight == 0.0
    assert status.target_xy_m == pytest.approx((0.0, 0.8))
    assert status.reference_speed_mps == 0.0
    assert command.left > 0.0


def test_tar_blends_the_reference_and_the_path_line() -> None:
    follower = PathFollower(EAST, PARAMS)
    _, status = follower.update((0.0, 0.25), 0.0, (0.0, 0.0), 1.0)
    # L = L0 / 2: lambda = 0.9375, Tar = lambda (r - p) + (1 - lambda) (foot - p).
    assert status.blend_weight == pytest.approx(0.9375)
    rx, ry = status.reference_xy_m
    assert ry == 0.0
    assert status.target_xy_m == pytest.approx((0.9375 * rx, -0.25))


def test_arrival_needs_the_goal_and_a_low_speed() -> None:
    goal = WaypointPath(waypoints=((1.0, 1.0),), altitude_m=1.0)
    follower = PathFollower(goal, PARAMS)
    _, status = follower.update((1.02, 1.0), 0.0, (0.2, 0.0), 1.0)
    assert not status.arrived  # close, but moving
    _, status = follower.update((1.1, 1.0), 0.0, (0.0, 0.0), 1.0)
    assert not status.arrived  # at rest, but 10 cm away
    _, status = follower.update((1.02, 1.01), 0.0, (0.01, 0.0), 1.03)
    assert status.arrived and status.distance_to_goal_m < 0.05
    _, status = follower.update((1.3, 1.0), 0.0, (0.3, 0.0), 1.0)
    assert status.arrived  # latched


@pytest.mark.parametrize(
    ("position", "yaw", "velocity"),
    [((math.nan, 0.0), 0.0, (0.0, 0.0)), ((0.0, 0.0), math.inf, (0.0, 0.0)),
     ((0.0, 0.0), 0.0, (0.0, -math.inf))],
)
def test_a_non_finite_pose_gives_no_horizontal_command(
    position: tuple[float, float], yaw: float, velocity: tuple[float, float]
) -> None:
    follower = PathFollower(EAST, PARAMS)
    follower.update((0.0, 0.0), 0.0, (0.0, 0.0), 1.0)
    before = follower.update((0.0, 0.0), 0.0, (0.0, 0.0), 1.0)[1]
    command, status = follower.update(position, yaw, velocity, 0.9)
    assert command.is_finite()
    assert (command.forward, command.left) == (0.0, 0.0)
    assert command.up > 0.0  # the altitude is still known and held
    assert not status.inputs_finite
    assert status.reference_xy_m == before.reference_xy_m
    command, status = follower.update((0.0, 0.0), 0.0, (0.0, 0.0), 1.0)
    assert status.inputs_finite and command.forward > 0.0


def test_a_non_finite_altitude_gives_no_vertical_command() -> None:
    follower = PathFollower(EAST, PARAMS)
    command, status = follower.update((0.0, 0.0), 0.0, (0.0, 0.0), math.nan)
    assert command.up == 0.0 and command.forward > 0.0
    assert not status.inputs_finite


def test_replace_path_restarts_progress_on_the_new_path() -> None:
    follower = PathFollower(EAST, PARAMS)
    for _ in range(30):
        _, status = follower.update((1.5, 0.0), 0.0, (0.3, 0.0), 1.0)
    assert status.progress == pytest.approx(0.375)
    detour = WaypointPath(waypoints=((1.5, 0.0), (1.5, 1.0), (2.5, 1.0)), altitude_m=1.0)
    follower.replace_path(detour)
    assert follower.path is detour
    command, status = follower.update((1.5, 0.0), 0.0, (0.3, 0.0), 1.0)
    assert status.progress == 0.0
    assert (status.previous_waypoint, status.next_waypoint) == (0, 1)
    assert command.left > 0.0  # the new path goes +y


def test_unknown_status_before_any_finite_input_is_nan() -> None:
    follower = PathFollower(EAST, PARAMS)
    command, status = follower.update((math.nan, 0.0), math.nan, (0.0, 0.0), math.nan)
    assert command == command.__class__()  # hover
    assert math.isnan(status.path_error_m) and not status.inputs_finite


_ANY = st.floats(allow_nan=True, allow_infinity=True)
_RATE = st.one_of(st.none(), _ANY)


@settings(max_examples=200, deadline=None)
@example(ticks=[(1e308, -1e308, 1e308, 1e308, 1e308, 1e308, 1e308, -1e308)])
@example(ticks=[(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, None, None),
                (1e300, 1e-300, 3.0, 1e300, -1e300, -1e300, 1e300, None)])
@given(ticks=st.lists(st.tuples(_ANY, _ANY, _ANY, _ANY, _ANY, _ANY, _RATE, _RATE),
                      min_size=1, max_size=12))
def test_any_input_gives_a_finite_command_within_limits(
    ticks: list[tuple[float, float, float, float, float, float, float | None, float | None]],
) -> None:
    follower = PathFollower(EAST, PARAMS)
    for x, y, yaw, vx, vy, altitude, climb, yaw_rate in ticks:
        command, status = follower.update(
            (x, y), yaw, (vx, vy), altitude, climb_rate_mps=climb, yaw_rate_rad_s=yaw_rate
        )
        values = (command.forward, command.left, command.up, command.yaw_ccw)
        assert all(math.isfinite(v) and abs(v) <= 1.0 for v in values)
        assert 0.0 <= status.progress <= 1.0
