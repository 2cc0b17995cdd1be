"""The path follower: waypoints in, one body-frame `Command` per control tick out.

Each tick, from the measured position p and velocity v (room frame), yaw and altitude:

1. Projection: the nearest point of the path to p (the foot of eq. (7)), searched from
   `search_window_m` behind the previous projection to `search_window_m` past the reference
   point, so a path that comes back close to itself cannot make the follower skip ahead.
   On the first tick of a path (none before) the drone joins it at the earliest segment
   within `join_tolerance_m` of the nearest distance: a closed loop starts at its start.
   Its segment gives the "previous" and "next" waypoints, its distance the path error L and
   its arc length the progress.
2. Reference point r (`reference.py`): moves along the path at the speed profile's pace,
   by lambda v_r dt, never more than `max_lead_m` ahead of the projection.
3. Compensation, eq. (7), with r in the role of the next waypoint:
   Tar = lambda (r - p) + (1 - lambda) (foot - p), the position error of the x and y loops
   (their position reference is p + Tar).
4. x and y, eq. (8), in the body frame. H_x maps the command to velocity; position is its
   integral, so C_x closes a position loop around H_x / s: C_x acts on the forward component
   of Tar, with its derivative on the measured forward velocity against the path velocity
   v_r t (t the path tangent at r). The feed-forward is the inverse of the delay-free plant
   applied to the path's motion, u_ff = (v_r + tau a_r) / K along t: without it the
   derivative on the measured velocity would brake every motion and the drone would trail r
   by (1 / K + K_p T_d) v / K_p, about 2 s times the speed. The room-frame vectors are
   rotated into the body frame by the yaw predicted for when the command acts,
   yaw + yaw_rate (delay + T/2), so a drone turning at a bend gets the command meant for
   the heading it will have. The measured velocity is first brought from its sample's time
   to the tick (`velocity_prediction.py`: eq. (1) on the commands sent), so the age of a
   late sample does not eat the loop's phase margin.
5. Altitude: C_altitude on the path altitude minus the altitude. Yaw: C_yaw on the wrapped
   heading error; the reference is the path tangent at r (`yaw_mode = "path"`: the front
   camera looks where the drone goes) or the heading the drone had when the path was given
   (`"hold"`).
6. Arrival: r is at the goal, p is within `arrival_tolerance_m` of it (3-D, the altitude
   included) and the horizontal speed is under `arrival_speed_mps`. It latches until the
   next `replace_path`; the loops keep holding the goal.

A non-finite position, velocity or yaw gives zero horizontal commands (a non-finite yaw also
a zero yaw command) and leaves the reference where it was; so does a position or velocity
beyond any room (`MAX_ABS_POSITION_M`, `MAX_ABS_SPEED_MPS`). A non-finite altitude gives a
zero vertical command. The status then says `inputs_finite = False`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from groundstation.control.compensation import blend_weight, compensate_towards
from groundstation.control.params import ControlParams
from groundstation.control.path import WaypointPath
from groundstation.control.pd import DiscretePd
from groundstation.control.plant import PlantParams
from groundstation.control.polyline import Polyline
from groundstation.control.reference import ReferencePoint, ReferenceState
from groundstation.control.speed_profile import Clearance, SpeedProfile, stopping_time_s
from groundstation.control.velocity_prediction import VelocityPredictor
from groundstation.types import Command, wrap_angle_rad

# Beyond these a pose or a velocity is garbage, however finite (and would overflow).
MAX_ABS_POSITION_M = 1e4
MAX_ABS_SPEED_MPS = 1e3


@dataclass(frozen=True, slots=True)
class FollowerStatus:
    """What the follower measured and decided on one tick (room frame, metres, radians).

    `previous_waypoint` and `next_waypoint` index the path's waypoints around the drone;
    `path_error_m` is L and `blend_weight` lambda of eq. (7), `target_xy_m` is Tar;
    `progress` is the projection's share of the path length. Unknown values (no finite
    input yet) are NaN.
    """

    previous_waypoint: int
    next_waypoint: int
    path_error_m: float
    blend_weight: float
    target_xy_m: tuple[float, float]
    reference_xy_m: tuple[float, float]
    reference_speed_mps: float
    yaw_reference_rad: float
    progress: float
    distance_to_goal_m: float
    arrived: bool
    inputs_finite: bool


class PathFollower:
    """Flies a `WaypointPath` with eq. (7) and the PD loops of eq. (8), one `update` per tick."""

    def __init__(
        self, path: WaypointPath, params: ControlParams, plant: PlantParams | None = None
    ) -> None:
        self.params = params
        self.plant = plant if plant is not None else PlantParams()
        dt = params.loop_period_s
        self._pd_x = DiscretePd(params.pd_x, dt)
        self._pd_y = DiscretePd(params.pd_y, dt)
        self._pd_altitude = DiscretePd(params.pd_altitude, dt)
        self._pd_yaw = DiscretePd(params.pd_yaw, dt)
        # How long after it is computed a horizontal command starts to act.
        self._command_lag_s = max(self.plant.x.delay_s, self.plant.y.delay_s) + dt / 2
        self._yaw_unwrapped_rad: float | None = None
        self._yaw_rate_rad_s = 0.0
        self._velocity = VelocityPredictor(self.plant, dt)
        self.replace_path(path)

    @property
    def path(self) -> WaypointPath:
        return self._path

    def replace_path(self, path: WaypointPath, clearance: Clearance | None = None) -> None:
        """Fly `path` from the next tick on (a re-plan). The PD loops keep their state; the
        progress restarts at the drone's projection near the new path's start, and the
        reference point starts there at the drone's speed along the path. With a
        `clearance` along it, the speed leaves the vehicle room to stop by itself."""
        f = self.params.follower
        self._path = path
        self._line = Polyline(path.waypoints)
        self._reference = ReferencePoint(self._line, self._profile(clearance),
                                         f.acceleration_mps2, f.max_lead_m)
        self._drone_arc_m: float | None = None
        self._held_yaw_rad: float | None = None
        self._arrived = False
        last = len(self._line.waypoint_indices) - 1
        start = self._line.vertices[0]
        self._status = FollowerStatus(
            previous_waypoint=0, next_waypoint=int(self._line.waypoint_indices[min(1, last)]),
            path_error_m=math.nan, blend_weight=math.nan, target_xy_m=(math.nan, math.nan),
            reference_xy_m=(float(start[0]), float(start[1])), reference_speed_mps=0.0,
            yaw_reference_rad=math.nan, progress=0.0, distance_to_goal_m=math.nan,
            arrived=False, inputs_finite=False,
        )

    def _profile(self, clearance: Clearance | None) -> SpeedProfile:
        f = self.params.follower
        slowest = max((self.plant.x, self.plant.y), key=lambda a: a.delay_s + a.time_constant_s)
        return SpeedProfile(
            self._line, self._path.speed_mps, f.acceleration_mps2, f.bend_speed_change_mps,
            f.bend_window_m, clearance=clearance,
            stopping_time_s=stopping_time_s(f.link_timeout_s, slowest),
        )

    def update(
        self,
        position_xy_m: tuple[float, float],
        yaw_rad: float,
        velocity_xy_mps: tuple[float, float],
        altitude_m: float,
        *,
        climb_rate_mps: float | None = None,
        yaw_rate_rad_s: float | None = None,
        velocity_age_s: float = 0.0,
    ) -> tuple[Command, FollowerStatus]:
        """One control tick. The velocity is in the room frame. The rates are optional
        measurements (a non-finite one counts as absent); without them the yaw rate is
        differenced from the yaw, and the altitude and yaw PDs differentiate their
        measurement if given a derivative time. `velocity_age_s` is how long before this tick
        the velocity was measured (0: now)."""
        climb_rate_mps, yaw_rate_rad_s = _measured(climb_rate_mps), _measured(yaw_rate_rad_s)
        up = self._pd_altitude.update(
            self._path.altitude_m - altitude_m, measurement=altitude_m,
            measured_rate=climb_rate_mps,
        )
        p = np.array(position_xy_m, dtype=float)
        v = np.array(velocity_xy_mps, dtype=float)
        self._track_yaw(yaw_rad, yaw_rate_rad_s)
        (px, py), (vx, vy) = position_xy_m, velocity_xy_mps
        plausible = (abs(px) <= MAX_ABS_POSITION_M and abs(py) <= MAX_ABS_POSITION_M
                     and abs(vx) <= MAX_ABS_SPEED_MPS and abs(vy) <= MAX_ABS_SPEED_MPS)
        if not (math.isfinite(yaw_rad) and plausible):
            return self._blind(up, yaw_rad, yaw_rate_rad_s)
        if self._held_yaw_rad is None:
            self._held_yaw_rad = yaw_rad
        dt = self.params.loop_period_s
        f = self.params.follower

        if self._drone_arc_m is None:
            projection = self._line.project_earliest(p, f.join_tolerance_m)
            along_mps = float(v @ self._line.direction_at(projection.arc_m))
            self._reference.start(projection.arc_m, along_mps)
        else:
            projection = self._line.project(
                p, self._drone_arc_m - f.search_window_m, self._reference.arc_m + f.search_window_m
            )
        self._drone_arc_m = projection.arc_m
        weight = blend_weight(projection.distance_m, self.params.compensation)
        ref = self._reference.advance(projection.arc_m, weight, dt)
        comp = compensate_towards(p, projection.foot_xy, ref.xy_m, self.params.compensation)

        forward, left = self._horizontal(np.array(comp.target_xy_m), v, ref, yaw_rad,
                                         velocity_age_s)
        yaw_reference = self._yaw_reference(ref.tangent)
        yaw_cmd = self._yaw_command(yaw_reference, yaw_rad, yaw_rate_rad_s)

        goal = self._line.goal_xy
        distance_to_goal = math.hypot(
            float(p[0] - goal[0]), float(p[1] - goal[1]), altitude_m - self._path.altitude_m
        )
        if (
            self._reference.at_goal
            and distance_to_goal < f.arrival_tolerance_m
            and math.hypot(float(v[0]), float(v[1])) < f.arrival_speed_mps
        ):
            self._arrived = True
        indices = self._line.waypoint_indices
        length = self._line.length_m
        self._status = FollowerStatus(
            previous_waypoint=int(indices[projection.segment]),
            next_waypoint=int(indices[min(projection.segment + 1, len(indices) - 1)]),
            path_error_m=comp.path_error_m,
            blend_weight=comp.weight,
            target_xy_m=comp.target_xy_m,
            reference_xy_m=(float(ref.xy_m[0]), float(ref.xy_m[1])),
            reference_speed_mps=ref.speed_mps,
            yaw_reference_rad=yaw_reference,
            progress=projection.arc_m / length if length > 0 else 1.0,
            distance_to_goal_m=distance_to_goal,
            arrived=self._arrived,
            inputs_finite=math.isfinite(altitude_m),
        )
        return Command(forward=forward, left=left, up=up, yaw_ccw=yaw_cmd), self._status

    def _horizontal(
        self, target_xy: np.ndarray, velocity_xy: np.ndarray, ref: ReferenceState, yaw_rad: float,
        velocity_age_s: float,
    ) -> tuple[float, float]:
        """The x and y PDs of eq. (8) in the body frame, with the path feed-forward."""
        if self.params.follower.path_feedforward:
            path_velocity = ref.speed_mps * ref.tangent
            path_acceleration = ref.acceleration_mps2 * ref.tangent
        else:
            path_velocity = path_acceleration = np.zeros(2)
        heading = yaw_rad + self._yaw_rate_rad_s * self._command_lag_s
        c, s = math.cos(heading), math.sin(heading)
        to_body = np.array([[c, s], [-s, c]])
        error_b = to_body @ target_xy
        velocity_b = self._velocity.predict(to_body @ velocity_xy, velocity_age_s)
        path_velocity_b, path_acceleration_b = to_body @ path_velocity, to_body @ path_acceleration
        commands = []
        for i, (pd, plant) in enumerate(((self._pd_x, self.plant.x), (self._pd_y, self.plant.y))):
            feedforward = (
                path_velocity_b[i] + plant.time_constant_s * path_acceleration_b[i]
            ) / plant.gain
            commands.append(pd.update(
                float(error_b[i]), measured_rate=float(velocity_b[i]),
                reference_rate=float(path_velocity_b[i]), feedforward=float(feedforward),
            ))
        self._velocity.sent(commands[0], commands[1])
        return commands[0], commands[1]

    def _track_yaw(self, yaw_rad: float, yaw_rate_rad_s: float | None) -> None:
        """Keep a continuous yaw (for the yaw PD's derivative) and the yaw rate."""
        if not math.isfinite(yaw_rad):
            return
        if self._yaw_unwrapped_rad is None:
            self._yaw_unwrapped_rad = yaw_rad
            differenced = 0.0
        else:
            step = wrap_angle_rad(yaw_rad - wrap_angle_rad(self._yaw_unwrapped_rad))
            self._yaw_unwrapped_rad += step
            differenced = step / self.params.loop_period_s
        self._yaw_rate_rad_s = differenced if yaw_rate_rad_s is None else yaw_rate_rad_s

    def _yaw_reference(self, tangent: np.ndarray) -> float:
        if self.params.follower.yaw_mode == "path" and tangent.any():
            return math.atan2(float(tangent[1]), float(tangent[0]))
        return self._held_yaw_rad if self._held_yaw_rad is not None else math.nan

    def _yaw_command(
        self, yaw_reference: float, yaw_rad: float, yaw_rate_rad_s: float | None
    ) -> float:
        error = yaw_reference - yaw_rad
        return self._pd_yaw.update(
            wrap_angle_rad(error) if math.isfinite(error) else math.nan,
            measurement=self._yaw_unwrapped_rad,
            measured_rate=yaw_rate_rad_s,
        )

    def _blind(
        self, up: float, yaw_rad: float, yaw_rate_rad_s: float | None
    ) -> tuple[Command, FollowerStatus]:
        """A tick without a usable pose: no horizontal command; yaw towards the last reference."""
        self._pd_x.reset()
        self._pd_y.reset()
        self._velocity.sent(0.0, 0.0)
        reference = self._status.yaw_reference_rad
        yaw_cmd = self._yaw_command(
            reference if math.isfinite(reference) else yaw_rad, yaw_rad, yaw_rate_rad_s
        )
        self._status = replace(self._status, reference_speed_mps=0.0, inputs_finite=False)
        return Command(forward=0.0, left=0.0, up=up, yaw_ccw=yaw_cmd), self._status


def _measured(rate: float | None) -> float | None:
    """An optional rate measurement, dropped when it is not finite."""
    return rate if rate is not None and math.isfinite(rate) else None
