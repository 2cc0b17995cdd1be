"""The follower, eq. (7) and the PD loops flying the plant models in lockstep at 15 Hz.

Targets at each path's default speed: RMS path error under 0.05 m, maximum under 0.15 m;
every sharp bend's overshoot within the maximum, the flight complete in at most 1.3 times
its length over its speed plus 5 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from groundstation.control.closed_loop import FollowTrajectory, simulate_follow
from groundstation.control.params import ControlParams, FollowerParams
from groundstation.control.path import WaypointPath, load_path
from groundstation.control.plant import PlantParams
from groundstation.control.tracking import TrackingReport, tracking_report
from groundstation.types import Pose

PATHS = ("square", "fig14_path")


def _fly(path: WaypointPath, params: ControlParams) -> tuple[FollowTrajectory, TrackingReport]:
    trajectory = simulate_follow(path, params, PlantParams())
    return trajectory, tracking_report(trajectory, path)


@pytest.mark.parametrize("name", PATHS)
def test_tracking_targets_at_the_default_speed(configs_dir: Path, name: str) -> None:
    path = load_path(configs_dir / "paths" / f"{name}.toml")
    trajectory, report = _fly(path, ControlParams())
    figures = (
        f"{name}: RMS {report.rms_path_error_m:.4f} m, max {report.max_path_error_m:.4f} m, "
        f"bends {[(b.angle_deg.__round__(), round(b.overshoot_m, 4)) for b in report.bends]}, "
        f"time {report.time_to_complete_s} s for {report.path_length_m:.2f} m"
    )
    assert trajectory.arrived, figures
    assert report.rms_path_error_m < 0.05, figures
    assert report.max_path_error_m < 0.15, figures
    assert report.bends, figures  # both paths have sharp bends to report
    assert all(b.overshoot_m < 0.15 for b in report.bends), figures
    cruise_s = report.path_length_m / path.speed_mps
    assert report.time_to_complete_s is not None
    assert cruise_s < report.time_to_complete_s < 1.3 * cruise_s + 5.0, figures
    assert np.isfinite(trajectory.commands).all()
    assert np.abs(trajectory.commands).max() <= 1.0
    goal = np.array([*path.waypoints[-1], path.altitude_m])
    assert np.linalg.norm(trajectory.positions_m[-1] - goal) < 0.05
    # The reference only ever moves forwards along the path.
    steps = np.hypot(*np.diff(trajectory.references_m, axis=0).T)
    assert steps.max() <= path.speed_mps / 15.0 + 1e-9


def test_without_the_path_feedforward_the_speed_is_not_reached(configs_dir: Path) -> None:
    # The paper's PD alone, derivative on the measured velocity: the drone trails its
    # reference and the flight takes far longer than its length over its speed.
    path = load_path(configs_dir / "paths" / "square.toml")
    _, with_feedforward = _fly(path, ControlParams())
    _, without = _fly(path, ControlParams(follower=FollowerParams(path_feedforward=False)))
    assert with_feedforward.time_to_complete_s is not None
    assert without.time_to_complete_s is not None
    assert without.time_to_complete_s > 1.6 * with_feedforward.time_to_complete_s


def test_a_start_off_the_path_joins_it_first(configs_dir: Path) -> None:
    path = load_path(configs_dir / "paths" / "square.toml")
    start = Pose(x_m=1.5, y_m=0.2, z_m=0.8, yaw_rad=1.0)  # 0.55 m off, lower, turned
    trajectory = simulate_follow(path, ControlParams(), PlantParams(), start=start)
    assert trajectory.arrived
    joined = int(np.argmax(trajectory.path_errors_m < 0.05))
    assert joined > 0 and trajectory.times_s[joined] < 6.0
    assert trajectory.path_errors_m[joined:].max() < 0.15
    assert abs(trajectory.positions_m[-1, 2] - path.altitude_m) < 0.05


def test_the_sharp_bends_of_the_fig14_path_are_found(configs_dir: Path) -> None:
    path = load_path(configs_dir / "paths" / "fig14_path.toml")
    trajectory = FollowTrajectory(
        times_s=np.zeros(1), positions_m=np.array([[0.5, 0.5, 1.2]]), yaw_rad=np.zeros(1),
        velocities_mps=np.zeros((1, 2)), commands=np.zeros((1, 4)),
        path_errors_m=np.zeros(1), references_m=np.array([[0.5, 0.5]]), time_to_complete_s=None,
    )
    bends = tracking_report(trajectory, path).bends
    corners = np.array([b.vertex_xy_m for b in bends])
    np.testing.assert_allclose(corners, [(1.2, 1.2), (1.2, 2.2), (2.5, 2.2), (2.3, 2.8)])
    assert [b.angle_deg for b in bends] == pytest.approx([45.0, 90.0, 108.43, 92.53], abs=0.1)
