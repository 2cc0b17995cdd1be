"""The runtime's parameters: the `[runtime]` tables of configs/default.toml.

The field defaults here ARE the documented defaults (a test keeps configs/default.toml in
step). A `--config FILE` and then a scenario's own `[runtime]` table override them key by
key. The control tick runs at `[control] loop_rate_hz`, the rate the PDs of eq. (8) are
discretised at: one number, so the two can never disagree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from groundstation.bus.schema import check_vehicle_name
from groundstation.bus.zenoh_bus import BusParams
from groundstation.config import FieldError, require
from groundstation.errors import InputError
from groundstation.flight.estimator import EstimatorParams
from groundstation.flight.obstacle_map import ObstacleMapParams
from groundstation.flight.safety import SafetyParams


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
    # An operator abort: "emergency" stops the motors at once (the AR.Drone's emergency, a
    # MAVLink force-disarm); "land" hovers `abort_hover_s`, then lands. `cmd/land` is the
    # controlled landing either way.
    abort_action: Literal["emergency", "land"] = "emergency"
    abort_hover_s: float = 2.0  # with abort_action = "land": hover this long, then land
    no_path_land_after_s: float = 10.0  # NO_PATH hovers this long for a new goal, then lands
    land_timeout_s: float = 20.0  # the link's land call, answer and descent
    mission_timeout_s: float = 300.0  # from take-off: land when the mission takes longer

    def __post_init__(self) -> None:
        for key in ("checks_timeout_s", "takeoff_timeout_s", "altitude_tolerance_m",
                    "altitude_timeout_s", "cruise_speed_mps", "land_timeout_s",
                    "mission_timeout_s"):
            require(getattr(self, key) > 0, key, "must be positive")
        for key in ("min_battery_pct", "settle_radius_m", "arrival_hover_s", "abort_hover_s",
                    "no_path_land_after_s"):
            require(getattr(self, key) >= 0, key, "must not be negative")
        require(self.min_battery_pct < 100, "min_battery_pct", "must be below 100")


@dataclass(frozen=True, slots=True)
class LogParams:
    """Where flights are recorded."""

    directory: str = "flights"  # `fly` makes a fresh folder under this one per flight
    tlog: bool = True  # also record the MAVLink link as a .tlog (MAVLink links only)

    def __post_init__(self) -> None:
        require(bool(self.directory.strip()), "directory", "must not be empty")


@dataclass(frozen=True, slots=True)
class RuntimeParams:
    """Everything the flight runtime needs besides the scenario, control and planner."""

    vehicle: str = "drone1"  # the zenoh key chunk: groundstation/<vehicle>/...
    connect_timeout_s: float = 10.0  # no drone heard this long after starting: an error
    link_loss_s: float = 3.5  # the drone silent this long: the link counts as lost
    localization: Literal["thread", "inline"] = "thread"  # where tiles are read in real time
    telemetry_buffer: int = 16  # telemetry samples kept between ticks (drop-oldest, counted)
    range_buffer: int = 8  # range sweeps kept between ticks (drop-oldest, counted)
    mission: MissionParams = MissionParams()
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    obstacle_map: ObstacleMapParams = field(default_factory=ObstacleMapParams)
    zenoh: BusParams = field(default_factory=BusParams)
    log: LogParams = LogParams()

    def __post_init__(self) -> None:
        try:
            check_vehicle_name(self.vehicle)
        except InputError as exc:
            raise FieldError("vehicle", str(exc)) from None
        require(self.connect_timeout_s > 0, "connect_timeout_s", "must be positive")
        require(self.link_loss_s > 0, "link_loss_s", "must be positive")
        require(self.telemetry_buffer >= 1, "telemetry_buffer", "must be at least 1")
        require(self.range_buffer >= 1, "range_buffer", "must be at least 1")
