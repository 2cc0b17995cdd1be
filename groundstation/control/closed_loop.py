"""The closed loop in lockstep: the follower flying the plant models of eq. (1), no I/O.

Every tick of the loop period T (1/15 s): the follower reads the exact state of the plants,
its command is held over [kT, (k+1)T) (the zero-order hold of the real link), and each plant
advances by one exact ZOH step (`DiscretePlant`, with its dead time as a delay of input
samples). The x and y plants are velocity plants in the body frame, as identified: forward
and left velocities, rotated into the room frame by the yaw. Each is stepped as
`position_plant` (H / s), whose output change over a tick is the exact body-frame
displacement; it is rotated by the mean yaw of the tick. The altitude and yaw plants
integrate already.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.control.follower import PathFollower
from groundstation.control.params import ControlParams
from groundstation.control.path import WaypointPath
from groundstation.control.plant import DiscretePlant, PlantParams, position_plant
from groundstation.control.polyline import Polyline
from groundstation.types import Pose


@dataclass(frozen=True, slots=True)
class FollowTrajectory:
    """One simulated flight, one row per tick (room frame)."""

    times_s: np.ndarray
    positions_m: np.ndarray
    yaw_rad: np.ndarray
    velocities_mps: np.ndarray
    commands: np.ndarray
    path_errors_m: np.ndarray
    references_m: np.ndarray
    time_to_complete_s: float | None

    @property
    def arrived(self) -> bool:
        return self.time_to_complete_s is not None


def default_start(path: WaypointPath) -> Pose:
    """At rest on the first waypoint at the path altitude, facing along the first leg."""
    line = Polyline(path.waypoints)
    heading = line.direction_at(0.0)
    yaw = math.atan2(float(heading[1]), float(heading[0])) if heading.any() else 0.0
    x, y = path.waypoints[0]
    return Pose(x_m=x, y_m=y, z_m=path.altitude_m, yaw_rad=yaw)


def simulate_follow(
    path: WaypointPath,
    params: ControlParams,
    plant_params: PlantParams,
    *,
    start: Pose | None = None,
    max_duration_s: float | None = None,
) -> FollowTrajectory:
    """Fly `path` from `start` (default: `default_start`) until arrival or `max_duration_s`.

    The default duration is three times the path's length over its speed, plus 10 s.
    Path errors are distances to the whole designed path, independent of the follower.
    """
    start = start if start is not None else default_start(path)
    line = Polyline(path.waypoints)
    if max_duration_s is None:
        max_duration_s = 3.0 * line.length_m / path.speed_mps + 10.0
    dt = params.loop_period_s
    follower = PathFollower(path, params, plant_params)
    forward = DiscretePlant(position_plant(plant_params.x), dt)
    left = DiscretePlant(position_plant(plant_params.y), dt)
    altitude = DiscretePlant(plant_params.altitude, dt)
    yaw = DiscretePlant(plant_params.yaw, dt)
    altitude.reset(start.z_m)
    yaw.reset(start.yaw_rad)
    position = np.array([start.x_m, start.y_m])

    rows: list[tuple[float, ...]] = []
    time_to_complete: float | None = None
    for k in range(math.ceil(max_duration_s / dt) + 1):
        psi = yaw.output
        rotation = _rotation(psi)
        velocity = rotation @ np.array([forward.rate, left.rate])
        command, status = follower.update(
            (float(position[0]), float(position[1])), psi,
            (float(velocity[0]), float(velocity[1])), altitude.output,
            climb_rate_mps=altitude.rate, yaw_rate_rad_s=yaw.rate,
        )
        rows.append((
            k * dt, *position, altitude.output, psi, *velocity,
            command.forward, command.left, command.up, command.yaw_ccw, *status.reference_xy_m,
        ))
        if status.arrived:
            time_to_complete = k * dt
            break
        body_before = np.array([forward.output, left.output])
        forward.step(command.forward)
        left.step(command.left)
        yaw.step(command.yaw_ccw)
        altitude.step(command.up)
        body_step = np.array([forward.output, left.output]) - body_before
        position = position + _rotation(0.5 * (psi + yaw.output)) @ body_step

    table = np.array(rows)
    positions = table[:, 1:4]
    return FollowTrajectory(
        times_s=table[:, 0],
        positions_m=positions,
        yaw_rad=table[:, 4],
        velocities_mps=table[:, 5:7],
        commands=table[:, 7:11],
        path_errors_m=line.distances_m(positions[:, :2]),
        references_m=table[:, 11:13],
        time_to_complete_s=time_to_complete,
    )


def _rotation(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])
