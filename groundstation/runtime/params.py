"""The runtime's parameters: the `[runtime]` tables of configs/default.toml.

The field defaults here ARE the documented defaults (a test keeps configs/default.toml in
step). A `--config FILE` and then a scenario's own `[runtime]` table override them key by
key. The control tick runs at `[control] loop_rate_hz`, the rate the PDs of eq. (8) are
discretised at: one number, so the two can never disagree. The flight core reads only the
`mission`, `estimator`, `safety`, `obstacle_map` and `traffic` sub-tables
(`flight.params.FlightParams`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from groundstation.bus.schema import check_vehicle_name
from groundstation.bus.settings import BusParams
from groundstation.config import FieldError, require
from groundstation.errors import InputError
from groundstation.flight.estimator import EstimatorParams
from groundstation.flight.obstacle_map import ObstacleMapParams
from groundstation.flight.params import MissionParams
from groundstation.flight.safety import SafetyParams
from groundstation.flight.traffic import TrafficParams
from groundstation.runtime.tick_schedule import TickMode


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
    # "deadline": a fixed grid; "camera": phase-locked to the fixes, every interval in
    # [T - slew, T + grace] (fresher fixes; not the default yet, docs/runtime.md)
    tick: TickMode = "deadline"
    tick_early_s: float = 0.015  # "camera": a fix this much before the floor runs the tick
    tick_slew_s: float = 0.003  # "camera": a tick may come this much less than T after the last
    # "camera": a tick waits this long past a period for its fix; each interval is in
    # [T - slew, T + grace] while the PD assumes T (20 ms flew the bursty soak's seed 3 off
    # its path)
    tick_grace_s: float = 0.005
    telemetry_buffer: int = 16  # telemetry samples kept between ticks (drop-oldest, counted)
    range_buffer: int = 8  # range sweeps kept between ticks (drop-oldest, counted)
    mission: MissionParams = field(default_factory=MissionParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    safety: SafetyParams = field(default_factory=SafetyParams)
    obstacle_map: ObstacleMapParams = field(default_factory=ObstacleMapParams)
    traffic: TrafficParams = field(default_factory=TrafficParams)
    zenoh: BusParams = field(default_factory=BusParams)
    log: LogParams = LogParams()

    def __post_init__(self) -> None:
        try:
            check_vehicle_name(self.vehicle)
        except InputError as exc:
            raise FieldError("vehicle", str(exc)) from None
        require(self.connect_timeout_s > 0, "connect_timeout_s", "must be positive")
        require(self.link_loss_s > 0, "link_loss_s", "must be positive")
        require(self.tick_early_s >= 0, "tick_early_s", "must not be negative")
        require(self.tick_grace_s >= 0, "tick_grace_s", "must not be negative")
        require(0 <= self.tick_slew_s <= 0.02, "tick_slew_s", "must be in [0, 0.02]")
        require(self.telemetry_buffer >= 1, "telemetry_buffer", "must be at least 1")
        require(self.range_buffer >= 1, "range_buffer", "must be at least 1")
