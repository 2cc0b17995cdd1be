"""The control parameters ([control] tables) and the plant ([plant] tables), from TOML.

Defaults are the paper's: C_x = C_y = 0.45 (1.64 s + 1) and C_altitude = 4 (eq. 8), L0 = 0.5 m
and n = 4 (eq. 7), the models of eq. (1). The yaw controller C_yaw = 1.0 is this project's
design (docs/control.md). Each table of a file overrides only the keys it names; the rest
keep their defaults.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from groundstation.config import build, require
from groundstation.control.compensation import CompensationParams
from groundstation.control.pd import PdGains
from groundstation.control.plant import PlantParams


@dataclass(frozen=True, slots=True)
class FollowerParams:
    """How the path follower moves its reference along the path and decides it has arrived."""

    yaw_mode: Literal["path", "hold"] = "path"
    path_feedforward: bool = True
    acceleration_mps2: float = 0.5
    bend_speed_change_mps: float = 0.1
    bend_window_m: float = 0.2
    max_lead_m: float = 0.3
    search_window_m: float = 0.5
    join_tolerance_m: float = 0.1
    arrival_tolerance_m: float = 0.05
    arrival_speed_mps: float = 0.05
    # Room to stop (speed_profile.py): the vehicle's own link timeout (the emulator's
    # [sim.failsafe] stick_timeout_s, ArduPilot's FS_GCS_TIMEOUT) and the body's radius.
    link_timeout_s: float = 1.0
    body_radius_m: float = 0.2

    def __post_init__(self) -> None:
        for name in (
            "link_timeout_s",
            "body_radius_m",
            "acceleration_mps2",
            "bend_speed_change_mps",
            "bend_window_m",
            "max_lead_m",
            "search_window_m",
            "join_tolerance_m",
            "arrival_tolerance_m",
            "arrival_speed_mps",
        ):
            require(getattr(self, name) > 0, name, "must be positive")


# Eq. (8): C_x = C_y = 0.45 (1.64 s + 1), C_altitude = 4; C_yaw = 1.0 (docs/control.md).
PAPER_PD_X = PdGains(gain=0.45, derivative_time_s=1.64, rate_limit_per_s=2.0)
PAPER_PD_Y = PdGains(gain=0.45, derivative_time_s=1.64, rate_limit_per_s=2.0)
PAPER_PD_ALTITUDE = PdGains(gain=4.0, rate_limit_per_s=4.0)
DESIGNED_PD_YAW = PdGains(gain=1.0, rate_limit_per_s=4.0)
PAPER_COMPENSATION = CompensationParams()
DEFAULT_FOLLOWER = FollowerParams()


@dataclass(frozen=True, slots=True)
class ControlParams:
    """Everything the follower and `tune` need besides the plant."""

    loop_rate_hz: float = 15.0
    pade_order: int = 6
    pd_x: PdGains = PAPER_PD_X
    pd_y: PdGains = PAPER_PD_Y
    pd_altitude: PdGains = PAPER_PD_ALTITUDE
    pd_yaw: PdGains = DESIGNED_PD_YAW
    compensation: CompensationParams = PAPER_COMPENSATION
    follower: FollowerParams = DEFAULT_FOLLOWER

    def __post_init__(self) -> None:
        # Above 100 Hz a tick outruns every link's telemetry and the runtime's timers.
        require(0 < self.loop_rate_hz <= 100, "loop_rate_hz",
                "must be positive and at most 100 Hz")
        require(1 <= self.pade_order <= 12, "pade_order", "must be in 1..12")

    @property
    def loop_period_s(self) -> float:
        return 1.0 / self.loop_rate_hz

    def pd(self, axis: str) -> PdGains:
        """The gains of axis 'x', 'y', 'altitude' or 'yaw'."""
        gains: PdGains = getattr(self, f"pd_{axis}")
        return gains


def control_params_from(doc: Mapping[str, Any], source: str) -> ControlParams:
    """The [control] table of a parsed TOML file (absent: the defaults)."""
    return build(ControlParams, doc.get("control", {}), source=source, where="control",
                 base=ControlParams())


def plant_params_from(doc: Mapping[str, Any], source: str) -> PlantParams:
    """The [plant] table of a parsed TOML file (absent: eq. (1))."""
    return build(PlantParams, doc.get("plant", {}), source=source, where="plant",
                 base=PlantParams())
