"""How well a flown trajectory followed its designed path: the figures the tests assert.

Path error is the distance from the drone to the whole designed path (the "path error" of
section V). At a sharp bend (a turn of at least `sharp_bend_rad`, measured as the speed
profile measures it) the overshoot is the largest path error while the drone is within
`bend_radius_m` of the bend's vertex.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.control.closed_loop import FollowTrajectory
from groundstation.control.path import WaypointPath
from groundstation.control.polyline import Polyline
from groundstation.control.speed_profile import bend_angle_rad


@dataclass(frozen=True, slots=True)
class BendOvershoot:
    vertex_xy_m: tuple[float, float]
    angle_deg: float
    overshoot_m: float


@dataclass(frozen=True, slots=True)
class TrackingReport:
    rms_path_error_m: float
    max_path_error_m: float
    bends: tuple[BendOvershoot, ...]
    time_to_complete_s: float | None
    path_length_m: float

    @property
    def max_bend_overshoot_m(self) -> float:
        return max((b.overshoot_m for b in self.bends), default=0.0)


def tracking_report(
    trajectory: FollowTrajectory,
    path: WaypointPath,
    *,
    sharp_bend_rad: float = math.radians(45.0),
    bend_window_m: float = 0.2,
    bend_radius_m: float = 0.3,
) -> TrackingReport:
    """RMS and maximum path error, the overshoot at each sharp bend, the time to complete."""
    line = Polyline(path.waypoints)
    errors = trajectory.path_errors_m
    xy = trajectory.positions_m[:, :2]
    interior = range(1, len(line.vertices) - 1)
    angles = {i: bend_angle_rad(line, i, bend_window_m) for i in interior}
    bends = []
    for i, angle in angles.items():
        # Of a corner spread over several vertices, report the vertex that turns the most.
        near_arc = [j for j in angles if j != i
                    and abs(line.arc_m[j] - line.arc_m[i]) < bend_window_m]
        if angle < sharp_bend_rad or any(angles[j] > angle for j in near_arc):
            continue
        vertex = line.vertices[i]
        near = np.hypot(*(xy - vertex).T) < bend_radius_m
        overshoot = float(errors[near].max()) if near.any() else math.nan
        bends.append(BendOvershoot(
            (float(vertex[0]), float(vertex[1])), math.degrees(angle), overshoot
        ))
    return TrackingReport(
        rms_path_error_m=float(np.sqrt(np.mean(np.square(errors)))),
        max_path_error_m=float(errors.max()),
        bends=tuple(bends),
        time_to_complete_s=trajectory.time_to_complete_s,
        path_length_m=line.length_m,
    )
