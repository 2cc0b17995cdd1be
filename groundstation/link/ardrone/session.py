"""The AR.Drone session rules, pure: what to configure, when to fly, what to refuse.

No sockets, no asyncio, no clock reads: navdata and the time come in as arguments, and the
adapter (`ardrone.adapter`) sends what these rules decide.
- CONFIG rounds (`ConfigRounds`): demo navdata with the time option, the camera, the limits;
  a round on the first packet, another whenever the drone is found back in bootstrap (it
  restarted, or declared the link lost) after a round has ended.
- the motion hold (`MotionHold`): the keep-alive repeats the caller's latest command, or
  hover once the caller has been silent for `timeout_s`.
- take-off (`takeoff_start`, `takeoff_refusal`): the drone's own refusals are state bits; a
  drone on the ground takes off on the rising edge of REF's take-off bit, after a flat trim.
- telemetry (`telemetry_from_navdata`): demo packets as `Telemetry`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from groundstation.link.ardrone.at import (
    HOVER_PCMD,
    AtCommand,
    Config,
    Pcmd,
    config,
    pcmd_from_command,
)
from groundstation.link.ardrone.config import limit_configs
from groundstation.link.ardrone.navdata import (
    DEMO_OPTIONS_MASK,
    ConfigHandshake,
    ControlState,
    DroneState,
    Navdata,
    demo_mode_configs,
    flight_state,
)
from groundstation.link.ardrone.options import TIME_OPTIONS_MASK
from groundstation.link.ardrone.params import ArdroneParams
from groundstation.types import HOVER, Command, FlightState, Telemetry

_MOTORS_ON = (ControlState.TRANS_TAKEOFF, ControlState.FLYING, ControlState.HOVERING,
              ControlState.TRANS_GOTOFIX, ControlState.TRANS_LANDING, ControlState.TRANS_LOOPING)
_TAKEOFF_REFUSALS = (
    (DroneState.EMERGENCY, "the drone is in emergency (motors cut): reset_emergency() first"),
    (DroneState.LOW_BATTERY, "battery too low (navdata VBAT_LOW)"),
    (DroneState.MOTORS_PROBLEM, "motors problem"),
    (DroneState.CUTOUT_DETECTED, "a motor cut-out was detected"),
    (DroneState.SOFTWARE_FAULT, "software fault"),
)


def navdata_configs() -> list[Config]:
    """Demo mode with the demo and time options (the time maps video stamps to our clock)."""
    options = DEMO_OPTIONS_MASK | TIME_OPTIONS_MASK
    return [config(c.key, options) if c.key == "general:navdata_options" else c
            for c in demo_mode_configs()]


def connect_configs(params: ArdroneParams) -> list[Config]:
    """Every CONFIG sent at connect, in order: navdata, camera, then the limits."""
    return [*navdata_configs(), config("video:video_channel", params.video_channel),
            *limit_configs(params.limits)]


def motors_on(navdata: Navdata) -> bool:
    if navdata.state & DroneState.EMERGENCY:
        return False
    if navdata.demo is None:
        return bool(navdata.state & DroneState.FLYING)
    return navdata.demo.control_state in _MOTORS_ON


def found_flying(navdata: Navdata) -> bool:
    """The take-off level to start the keep-alive with: a drone found in the air (a
    restarted ground station) keeps flying, and hovers, until the caller decides."""
    return motors_on(navdata) and flight_state(navdata) is not FlightState.LANDING


def takeoff_refusal(state: DroneState) -> str | None:
    """Why the drone will not take off in `state`, or None."""
    return next((why for bit, why in _TAKEOFF_REFUSALS if state & bit), None)


class TakeoffStart(enum.Enum):
    """How a take-off starts from what navdata reports."""

    FLYING = "already flying: set the take-off level and return"
    LANDING = "landing: refuse until it has landed"
    TAKING_OFF = "taking off: set the take-off level, wait"
    FROM_GROUND = "clear the take-off level, flat trim, then set it (the rising edge)"


def takeoff_start(navdata: Navdata) -> TakeoffStart:
    state = flight_state(navdata)
    if state is FlightState.FLYING:
        return TakeoffStart.FLYING
    if state is FlightState.LANDING:
        return TakeoffStart.LANDING
    if state is FlightState.TAKING_OFF:
        return TakeoffStart.TAKING_OFF
    return TakeoffStart.FROM_GROUND


def takeoff_settled(navdata: Navdata) -> bool:
    """The take-off is over: the drone flies, or it refused."""
    return flight_state(navdata) is FlightState.FLYING or takeoff_refusal(navdata.state) is not None


def telemetry_from_navdata(navdata: Navdata, time_s: float) -> Telemetry | None:
    """A demo packet as a `Telemetry` sample measured at `time_s`; None without demo data."""
    d = navdata.demo
    if d is None:
        return None
    return Telemetry(
        time_s=time_s, roll_rad=d.roll_rad, pitch_rad=d.pitch_rad, yaw_rad=d.yaw_rad,
        altitude_m=d.altitude_m, vx_body_mps=d.vx_body_mps, vy_body_mps=d.vy_body_mps,
        vz_mps=d.vz_mps, battery_pct=float(d.battery_pct), armed=motors_on(navdata),
        flight_state=flight_state(navdata))


class MotionHold:
    """The motion command the keep-alive repeats: the caller's latest, or hover once the
    caller has been silent for `timeout_s` (a hung control loop leaves the drone holding
    its position)."""

    def __init__(self, timeout_s: float) -> None:
        self._timeout_s = timeout_s
        self._command = HOVER
        self._command_s = -math.inf
        self.caller_silent = True

    def set(self, command: Command, now_s: float) -> None:
        self._command, self._command_s = command, now_s

    def pcmd(self, now_s: float) -> tuple[Pcmd, bool]:
        """The PCMD to send now, and whether the caller has just gone silent."""
        if now_s - self._command_s > self._timeout_s:
            went_silent = not self.caller_silent and self._command_s > -math.inf
            self.caller_silent = True
            return HOVER_PCMD, went_silent
        self.caller_silent = False
        return pcmd_from_command(self._command), False


@dataclass(frozen=True, slots=True)
class RoundStep:
    """What one navdata packet asks of the adapter during the CONFIG rounds."""

    commands: Sequence[AtCommand]
    started_again: bool  # the drone was found back in bootstrap: a new round started
    failed: Sequence[Config]  # this round ended with these not acknowledged
    done: bool  # this round ended with every CONFIG acknowledged and demo packets flowing


class ConfigRounds:
    """The CONFIG handshake, round by round (see the module note)."""

    def __init__(self, configs: Sequence[Config], handshake: ConfigHandshake) -> None:
        self._configs = list(configs)
        self.handshake = handshake
        self._round: Literal["running", "done", "failed"] | None = None
        self._failed_from = 0  # where this round's failures start in handshake.failed

    def poll(self, navdata: Navdata, now_s: float) -> RoundStep:
        handshake = self.handshake
        bootstrap = bool(navdata.state & DroneState.NAVDATA_BOOTSTRAP)
        started_again = False
        if handshake.idle and (self._round is None or (bootstrap and self._round != "running")):
            started_again = self._round is not None
            self._round = "running"
            self._failed_from = len(handshake.failed)
            handshake.submit(*self._configs)
        commands = handshake.poll(navdata.state, now_s)
        failed: list[Config] = []
        done = False
        if self._round == "running" and handshake.idle:
            failed = handshake.failed[self._failed_from:]
            if failed:
                self._round = "failed"
            elif navdata.demo is not None and navdata.state & DroneState.NAVDATA_DEMO:
                self._round = "done"
                done = True
        return RoundStep(commands, started_again, failed, done)
