"""Things in the room that move: other vehicles heard on the bus and tracked range objects.

Both reach the planner as the same `MovingObstacle`: a disc at a place, moving at a constant
velocity since it was seen, with an uncertainty that grows with the prediction's age. A peer
vehicle arrives as a `PeerObservation` (its published `state` and `path`, checked), a range
object as a track of associated range hits (`ObstacleMap.moving`).
"""

from __future__ import annotations

from dataclasses import dataclass

from groundstation.planning.geometry import Point


@dataclass(frozen=True, slots=True)
class MovingObstacle:
    """A disc moving at constant velocity, room frame, on the flight core's clock."""

    key: str  # "peer:<vehicle>" or "track:<number>": stable over the flight
    x_m: float  # centre when seen
    y_m: float
    vx_mps: float
    vy_mps: float
    radius_m: float  # a disc that covers it
    sigma_m: float  # 1-sigma uncertainty of the centre when seen
    seen_s: float  # when it was seen, the flight core's clock (TickInputs.now_s)
    intent: tuple[Point, ...] = ()  # its designed path ahead, when it publishes one


@dataclass(frozen=True, slots=True)
class PeerObservation:
    """One checked `state` of another vehicle on the bus (with its latest `path`)."""

    vehicle: str
    received_s: float  # when it arrived, the flight core's clock (not the peer's stamp)
    phase: str  # the peer's flight phase ("follow", "hover", "landed", ...)
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    radius_m: float  # its body radius as it published it
    sigma_m: float  # its own estimate's 1-sigma
    path: tuple[Point, ...] = ()  # its designed path's remaining waypoints, when published
