"""Ground truth: the true trajectory, collisions, clearance and the figures a flight is scored on.

The drone is a disc of radius r (config `disc_radius_m`) at the true position. Against every
raw obstacle rectangle, every moving box where it is now, every other airborne vehicle (a disc
of its own radius) and every wall, its clearance is the signed distance from the centre minus
r; a collision is the onset of a negative clearance with one surface (touching the same box
for a second counts once; leaving and touching again counts twice). Only airborne time
counts: a drone standing on the floor cannot hit a box. A ghost (not `solid`) meets no
vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sim_bridge.dynamics import KinematicState
from sim_bridge.world import WALL_NAMES, World


@dataclass(frozen=True, slots=True)
class TrajectoryPoint:
    """One recorded true pose, room frame."""

    t_s: float
    x_m: float
    y_m: float
    z_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


@dataclass(frozen=True, slots=True)
class Collision:
    t_s: float
    surface: str  # "obstacle 2", "moving obstacle 0", "vehicle drone2", "wall x_max"
    x_m: float
    y_m: float


class TruthRecorder:
    """Accumulates the truth, one physics step at a time."""

    def __init__(
        self,
        world: World,
        disc_radius_m: float,
        goal_xy_m: tuple[float, float],
        goal_tolerance_m: float,
        record_every_steps: int,
        *,
        vehicle: str = "",
        solid: bool = True,
    ) -> None:
        self._world = world
        self._vehicle = vehicle
        self._solid = solid
        self._box_names = [*(f"obstacle {i}" for i in range(len(world.obstacles))),
                           *(f"moving obstacle {i}" for i in range(len(world.moving)))]
        self._radius = disc_radius_m
        self._goal = goal_xy_m
        self._goal_tolerance = goal_tolerance_m
        self._record_every = max(1, record_every_steps)
        self._steps = 0
        self._in_contact: set[str] = set()
        self.trajectory: list[TrajectoryPoint] = []
        self.collisions: list[Collision] = []
        self.collision_time_s = 0.0
        self.clearance_m = math.inf  # now
        self.min_clearance_m = math.inf
        self.min_obstacle_distance_m = math.inf
        self.min_vehicle_separation_m = math.inf  # centre to centre, both airborne
        self.min_goal_distance_m = math.inf
        self.goal_distance_m = math.inf
        self.flight_time_s = 0.0
        self.distance_flown_m = 0.0
        self.max_tilt_rad = 0.0
        self.max_speed_mps = 0.0
        self.max_altitude_m = 0.0
        self._last_xy: tuple[float, float] | None = None

    def update(
        self, t_s: float, dt_s: float, state: KinematicState, *, airborne: bool
    ) -> list[Collision]:
        """Record the state at t_s (after a step of dt_s); the collisions that began now."""
        pose = state.pose
        if self._steps % self._record_every == 0:
            self.trajectory.append(
                TrajectoryPoint(
                    t_s, pose.x_m, pose.y_m, pose.z_m, pose.roll_rad, pose.pitch_rad, pose.yaw_rad
                )
            )
        self._steps += 1
        self.goal_distance_m = math.hypot(pose.x_m - self._goal[0], pose.y_m - self._goal[1])
        if self._last_xy is not None and airborne:
            self.distance_flown_m += math.hypot(
                pose.x_m - self._last_xy[0], pose.y_m - self._last_xy[1]
            )
        self._last_xy = (pose.x_m, pose.y_m)
        if not airborne:
            self._in_contact.clear()
            self.clearance_m = math.inf
            return []
        self.flight_time_s += dt_s
        self.min_goal_distance_m = min(self.min_goal_distance_m, self.goal_distance_m)
        self.max_tilt_rad = max(
            self.max_tilt_rad, math.acos(math.cos(pose.roll_rad) * math.cos(pose.pitch_rad))
        )
        self.max_speed_mps = max(self.max_speed_mps, math.hypot(state.vx_mps, state.vy_mps))
        self.max_altitude_m = max(self.max_altitude_m, pose.z_m)
        r = self._radius
        contacts: set[str] = set()
        walls = self._world.wall_distances_m(pose.x_m, pose.y_m)
        clearance = min(walls) - r
        if clearance < 0:
            contacts.update(f"wall {n}" for n, d in zip(WALL_NAMES, walls, strict=True) if d < r)
        boxes = self._world.obstacles
        if self._world.moving:
            boxes = (*boxes, *self._world.moving_boxes_at(t_s))
        for name, box in zip(self._box_names, boxes, strict=True):
            d = box.signed_distance_m(pose.x_m, pose.y_m)
            if d < self.min_obstacle_distance_m:
                self.min_obstacle_distance_m = d
            if d - r < clearance:
                clearance = d - r
            if d < r:
                contacts.add(name)
        peers = self._world.others(self._vehicle) if self._solid and self._world.vehicles else ()
        for name, disc in peers:
            between = math.hypot(pose.x_m - disc.x_m, pose.y_m - disc.y_m)
            self.min_vehicle_separation_m = min(self.min_vehicle_separation_m, between)
            d = between - disc.radius_m
            if d - r < clearance:
                clearance = d - r
            if d < r:
                contacts.add(f"vehicle {name}")
        self.clearance_m = clearance
        self.min_clearance_m = min(self.min_clearance_m, clearance)
        if not contacts and not self._in_contact:
            return []
        if contacts:
            self.collision_time_s += dt_s
        started = [
            Collision(t_s, s, pose.x_m, pose.y_m) for s in sorted(contacts - self._in_contact)
        ]
        self._in_contact = contacts
        self.collisions.extend(started)
        return started

    @property
    def in_collision(self) -> bool:
        return bool(self._in_contact)

    def summary(self) -> dict[str, Any]:
        """The truth part of the score (None where nothing was flown)."""

        def finite(v: float) -> float | None:
            return round(v, 4) if math.isfinite(v) else None

        return {
            "reached_goal": self.min_goal_distance_m <= self._goal_tolerance,
            "goal_tolerance_m": self._goal_tolerance,
            "min_distance_to_goal_m": finite(self.min_goal_distance_m),
            "final_distance_to_goal_m": finite(self.goal_distance_m),
            "collisions": len(self.collisions),
            "collision_time_s": round(self.collision_time_s, 4),
            "collided_with": sorted({c.surface for c in self.collisions}),
            "min_clearance_m": finite(self.min_clearance_m),
            "min_obstacle_distance_m": finite(self.min_obstacle_distance_m),
            "min_vehicle_separation_m": finite(self.min_vehicle_separation_m),
            "flight_time_s": round(self.flight_time_s, 4),
            "distance_flown_m": round(self.distance_flown_m, 4),
            "max_tilt_deg": round(math.degrees(self.max_tilt_rad), 3),
            "max_speed_mps": round(self.max_speed_mps, 4),
            "max_altitude_m": round(self.max_altitude_m, 4),
        }
