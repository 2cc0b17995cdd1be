"""The front-facing range sensor: the nearest obstacle face in each angular sector.

The field of view is centred on the forward axis and cut into `sectors` equal sectors,
numbered from the left edge clockwise, as OBSTACLE_DISTANCE orders them. Each sector casts
`rays_per_sector` rays spread evenly across it and reports the nearest hit within range (the
walls too when `sees_walls`: a range sensor cannot tell a wall from a box; moving boxes where
they are at the scan's time, and the other airborne vehicles as discs). Obstacles are
floor-to-ceiling boxes and the sensor is taken as level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from groundstation.types import Pose
from sim_bridge.config import RangeSensorParams
from sim_bridge.world import World


@dataclass(frozen=True, slots=True)
class RangeScan:
    """One scan. Sector i is centred `bearings_rad[i]` counter-clockwise from forward."""

    bearings_rad: tuple[float, ...]
    distances_m: tuple[float | None, ...]  # None: nothing within range
    sector_width_rad: float
    min_range_m: float
    max_range_m: float


class RangeSensor:
    """Ray-cast scans of the world from a pose."""

    def __init__(
        self,
        params: RangeSensorParams,
        range_m: float,
        world: World,
        rng: np.random.Generator,
        *,
        vehicle: str = "",
    ) -> None:
        self._params = params
        self._vehicle = vehicle  # itself: not in its own way
        self._range_m = range_m
        self._world = world
        self._rng = rng
        self._noise_std = params.noise.std_m if params.noise.enabled else 0.0
        fov = math.radians(params.fov_deg)
        self._width = fov / params.sectors
        self._bearings = tuple(fov / 2 - (i + 0.5) * self._width for i in range(params.sectors))
        n = params.rays_per_sector
        # Ray offsets inside a sector, symmetric about its centre: (sectors, rays), flattened.
        offsets = (np.arange(n) + 0.5) / n - 0.5
        self._rays = (np.array(self._bearings)[:, None] + offsets[None, :] * self._width).ravel()

    @property
    def range_m(self) -> float:
        return self._range_m

    def scan(self, pose: Pose, t_s: float = 0.0) -> RangeScan:
        """The scan from `pose` at simulated time t_s (where the moving boxes are then)."""
        p = self._params
        hits = self._world.ray_distances_m(
            pose.x_m, pose.y_m, pose.yaw_rad + self._rays, walls=p.sees_walls, t_s=t_s,
            viewer=self._vehicle,
        )
        nearest = hits.reshape(p.sectors, p.rays_per_sector).min(axis=1)
        seen = nearest <= self._range_m
        if self._noise_std > 0:
            nearest = nearest + self._rng.normal(0.0, self._noise_std, nearest.shape)
        readings = np.clip(nearest, p.min_range_m, self._range_m)
        return RangeScan(
            bearings_rad=self._bearings,
            distances_m=tuple(d if s else None
                              for d, s in zip(readings.tolist(), seen.tolist(), strict=True)),
            sector_width_rad=self._width,
            min_range_m=p.min_range_m,
            max_range_m=self._range_m,
        )
