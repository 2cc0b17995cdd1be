"""What the flight core is tuned with: `MissionParams` (`[runtime.mission]`) and
`FlightParams`, the part of the `[runtime]` tables the core reads.

The core reads only its own tables (mission, estimator, safety, obstacle map, traffic); the
runtime's `RuntimeParams` (`groundstation.runtime.params`, the whole `[runtime]` table with
the link, bus and log settings) satisfies `FlightParams` as it is, so the TOML layout stays
one table while the core never sees the bus or the log.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from groundstation.config import require
from groundstation.flight.estimator import EstimatorParams
from groundstation.flight.obstacle_map import ObstacleMapParams
from groundstation.flight.safety import SafetyParams
from groundstation.flight.traffic import TrafficParams


@dataclass(frozen=True, slots=True)
class MissionParams:
    """The mission's phases: what each waits for and how long."""

    checks_timeout_s: float = 10.0  # fresh telemetry and camera frames, before take-off
    min_battery_pct: float = 20.0  # no take-off below this charge
    takeoff_timeout_s: float = 20.0  # the link's take-off call, answer and climb
    altitude_tolerance_m: float = 0.1  # the altitude phase ends this close to the mission's
    altitude_timeout_s: float = 15.0  # ... or lands after this long
    cruise_speed_mps: float = 0.3  # speed of the reference along the designed path
    settle_radius_m: float = 0.3  # progress is not watched this close to the goal
    arrival_hover_s: float = 2.0  # hover at the goal this long before landing
    # An operator abort holds position this long, then lands; stopping the motors is the
    # operator's confirmed kill (the link's emergency), never an abort.
    abort_hover_s: float = 2.0
    no_path_land_after_s: float = 10.0  # NO_PATH hovers this long for a new goal, then lands
    # FOLLOW not `STUCK_PROGRESS_M` nearer the goal for this long (held for things that move,
    # re-planning around them in circles): NO_PATH, and no more re-plans until a new goal.
    stuck_after_s: float = 30.0
    # While a re-plan around a sensed obstacle is designed (beside the tick), the drone flies
    # on along its old path as long as this much of it ahead is clear; it holds only nearer.
    replan_lead_m: float = 0.5
    land_timeout_s: float = 20.0  # the link's land call, answer and descent
    mission_timeout_s: float = 300.0  # from take-off: land when the mission takes longer

    def __post_init__(self) -> None:
        for key in ("checks_timeout_s", "takeoff_timeout_s", "altitude_tolerance_m",
                    "altitude_timeout_s", "cruise_speed_mps", "land_timeout_s",
                    "mission_timeout_s", "stuck_after_s", "replan_lead_m"):
            require(getattr(self, key) > 0, key, "must be positive")
        for key in ("min_battery_pct", "settle_radius_m", "arrival_hover_s", "abort_hover_s",
                    "no_path_land_after_s"):
            require(getattr(self, key) >= 0, key, "must not be negative")
        require(self.min_battery_pct < 100, "min_battery_pct", "must be below 100")


class FlightParams(Protocol):
    """The `[runtime]` sub-tables the flight core reads."""

    @property
    def mission(self) -> MissionParams: ...
    @property
    def estimator(self) -> EstimatorParams: ...
    @property
    def safety(self) -> SafetyParams: ...
    @property
    def obstacle_map(self) -> ObstacleMapParams: ...
    @property
    def traffic(self) -> TrafficParams: ...
