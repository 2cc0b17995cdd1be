"""What the contract suite tells a scripted vehicle (its report, its answers, the timeouts)
and what it knows of each adapter (`Capabilities`: where it differs by design).

Shared by every driver (tests/link/drivers.py) and the scripted AR.Drone
(tests/link/ardrone/peer.py), in the project's values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from groundstation.types import FlightState

Answer = Literal["accept", "deny", "silent"]
Request = Literal["takeoff", "land", "emergency"]

CONNECT_TIMEOUT_S = 1.5
LINK_LOSS_S = 0.8


@dataclass(frozen=True)
class Report:
    """What the vehicle reports, in the project's frames."""

    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    altitude_m: float = 0.0
    forward_mps: float = 0.0
    left_mps: float = 0.0
    up_mps: float = 0.0
    battery_pct: int = 80
    armed: bool = False
    flight_state: FlightState = FlightState.LANDED


@dataclass(frozen=True)
class Capabilities:
    """Where an adapter differs from the contract's plain case, by design."""

    scripted: bool = True  # the vehicle reports, answers, falls silent and pushes as told
    sees_each_command: bool = True  # False: it holds the latest command and sees it repeated
    refusal_says: str = "refused by the vehicle"  # how a refused take-off reads
    grey_frames: bool = False  # frames come grey (H x W): compared with the grey of the image
    reports_emergency: bool = False  # after `emergency` the telemetry says EMERGENCY
    flight_change_s: float = 3.0  # how long a take-off or a landing may take
