"""The simulated drone: dynamics, world, sensors, failsafes and truth, with no clock of its own.

`SimDrone` is a pure core. Time only moves when the caller says so (`step_to(t_s)`), in fixed
physics steps of `1 / physics_rate_hz` (5 ms by default, so the 0.1 s dead time of eq. (1) is
exactly 20 samples); whatever was commanded last is held over each step. The same seed and the
same calls give bit-identical trajectories, which is what lockstep tests rely on; real time is
just a caller that calls `step_to(wall clock)`.

Flight phases, like a small autopilot's:

    LANDED --arm, takeoff--> TAKING_OFF --at height--> FLYING --land / failsafe--> LANDING
       ^                                                                              |
       +---------------------------- touchdown: disarm ----------------------------- +

While taking off and landing the autopilot flies the altitude itself (take-off: a
proportional loop with rate damping on the altitude plant, which reaches the take-off height
without overshoot; landing: a constant descent) and ignores the sticks. While flying, the
sticks are the normalized inputs V_in of eq. (1): forward, left, vertical speed (0 holds the
altitude) and yaw rate, unless an autopilot's own loops are installed (`flight_controller`,
the MAVLink personalities' inner loops): their command then replaces the stick.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from groundstation.types import HOVER, Command, Pose
from sim_bridge.battery import Battery
from sim_bridge.config import SimConfig, floor_and_camera
from sim_bridge.disturbances import Wind
from sim_bridge.dynamics import KinematicState, QuadrotorDynamics
from sim_bridge.failsafe import LinkEvent, LinkWatchdog
from sim_bridge.range_sensor import RangeScan, RangeSensor
from sim_bridge.sensors import AttitudeMeasurement, FlowMeasurement, TelemetrySensors
from sim_bridge.truth import TrajectoryPoint, TruthRecorder
from sim_bridge.world import Disc, World

if TYPE_CHECKING:
    from groundstation.scenario import Scenario
    from sim_bridge.camera import BottomCamera, Frame

SCORE_SCHEMA = "sim_bridge.score/1"
MAX_EVENTS = 1000
MIN_TAKEOFF_HEIGHT_M = 0.2
TAKEOFF_SETTLED_RATE_MPS = 0.01


class VehiclePhase(enum.Enum):
    """Where the simulated vehicle is in its flight (the ground station's flight phases are
    another thing: `groundstation.flight`)."""

    LANDED = "landed"
    TAKING_OFF = "taking_off"
    FLYING = "flying"
    LANDING = "landing"


class CommandVerdict(enum.Enum):
    """The answer to a command; each link maps it to its own result codes."""

    ACCEPTED = "accepted"
    TEMPORARILY_REJECTED = "temporarily_rejected"  # valid, not now: retry after fixing state
    DENIED = "denied"  # retrying the same command will not work


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """The SimDrone's answer to arm, disarm, take-off or land, and why."""

    verdict: CommandVerdict
    reason: str


@dataclass(frozen=True, slots=True)
class Event:
    t_s: float
    kind: str
    detail: str


class FlightController(Protocol):
    """An autopilot's own loops on board (`sim_bridge.mavlink.personality`): called before
    every physics step; a Command replaces the stick while flying, None leaves the stick."""

    def step(self, t_s: float) -> Command | None: ...


class SimDrone:
    """One simulated quadrotor in one scenario's room."""

    def __init__(
        self,
        scenario: Scenario,
        config: SimConfig,
        *,
        seed: int | None = None,
        camera: bool = True,
        world: World | None = None,
        solid: bool = True,
    ) -> None:
        """`world`: a room shared with other vehicles (`sim_bridge.fleet`; default: its own);
        `solid`: false for a ghost that no other vehicle sees or hits."""
        self.scenario = scenario
        self.config = config
        self.seed = config.seed if seed is None else seed
        wind_rng, sensor_rng, range_rng, camera_rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(4)
        )
        self.world = World.from_scenario(scenario) if world is None else world
        self.solid = solid
        self._shared = world is not None  # alone in its own world, nobody looks for it there
        self.dt_s = config.dt_s
        self._k = 0  # physics steps taken; time is k * dt exactly
        x0, y0 = scenario.mission.start
        self.dynamics = QuadrotorDynamics(config.plant, self.dt_s, x0, y0, config.start_yaw_rad)
        self.wind = Wind(config.drift, config.gusts, self.dt_s, wind_rng)
        self.battery = Battery(config.battery)
        self.watchdog = LinkWatchdog(config.failsafe)
        self.sensors = TelemetrySensors(config, sensor_rng)
        range_m = config.range_sensor.range_m or scenario.sensing.range_m
        self.range_sensor = (
            RangeSensor(config.range_sensor, range_m, self.world, range_rng,
                        vehicle=config.vehicle)
            if config.range_sensor.enabled
            else None
        )
        self.camera: BottomCamera | None = None
        if camera and config.camera.enabled:
            from sim_bridge.camera import BottomCamera  # rendering only when a camera is wanted

            floor, model = floor_and_camera(scenario)
            self.camera = BottomCamera(config.camera, camera_rng, floor, model)
        self.truth = TruthRecorder(
            self.world,
            config.disc_radius_m,
            scenario.mission.goal,
            config.goal_tolerance_m,
            record_every_steps=round(config.physics_rate_hz / config.truth.record_rate_hz),
            vehicle=config.vehicle,
            solid=solid,
        )
        self.phase = VehiclePhase.LANDED
        self.armed = False
        self.took_off = False
        self.crashed = False
        self.stick = HOVER
        self.flight_controller: FlightController | None = None
        self.takeoff_height_m = config.takeoff_height_m or scenario.mission.altitude_m
        self.events: list[Event] = []
        self.failsafes = {"stick_lost": 0, "gcs_lost": 0, "battery_low": 0}
        self.rejected_sticks = 0
        self._battery_failsafe_done = False
        self._landed_at_s = 0.0
        self._state = self.dynamics.state()
        self._place()
        self.truth.update(0.0, 0.0, self._state, airborne=False)

    # ----- time ------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self._k * self.dt_s

    def step_to(self, t_s: float) -> None:
        """Advance the physics to the last step boundary at or before t_s (never backwards)."""
        target = math.floor(t_s / self.dt_s + 1e-9)
        while self._k < target:
            self._step()

    def _step(self) -> None:
        t0 = self.time_s
        for event in self.watchdog.update(t0):
            self._on_link_event(event)
        self._check_battery()
        fc = self.flight_controller
        override = fc.step(t0) if fc is not None else None
        if self.phase is not VehiclePhase.LANDED:
            wind = self.wind.step()
            self.dynamics.step(self._phase_command(override), *wind)
        self._k += 1
        self.battery.step(self.dt_s, armed=self.armed)
        self._advance_phase()
        self._state = self.dynamics.state()
        self._place()
        started = self.truth.update(self.time_s, self.dt_s, self._state, airborne=self.airborne)
        for collision in started:
            self._log(
                "collision", f"{collision.surface} at ({collision.x_m:.3f}, {collision.y_m:.3f})"
            )
        if started and self.config.crash_on_collision:
            self.crashed = True
            self._touch_down("crashed")

    def _place(self) -> None:
        """Where the other vehicles of a shared room find this one."""
        if not self._shared:
            return
        p = self._state.pose
        self.world.place_vehicle(self.config.vehicle, Disc(
            p.x_m, p.y_m, self.config.disc_radius_m, self.solid and self.airborne))

    def _phase_command(self, override: Command | None) -> Command:
        alt = self.dynamics.altitude_m
        if self.phase is VehiclePhase.TAKING_OFF:
            cfg = self.config
            up = (
                cfg.takeoff_gain_per_m * (self.takeoff_height_m - alt)
                - cfg.takeoff_rate_gain_per_mps * self.dynamics.climb_rate_mps
            )
            return Command(up=max(-1.0, min(1.0, up)))
        if self.phase is VehiclePhase.LANDING:
            return Command(up=-self.config.land_speed_mps / self.config.plant.altitude.gain)
        if self.phase is VehiclePhase.FLYING:
            if override is not None:
                cmd = override
            else:
                cmd = HOVER if self.watchdog.stick_lost else self.stick
            if alt >= self.config.max_altitude_m and cmd.up > 0:  # the altitude limit
                cmd = Command(cmd.forward, cmd.left, 0.0, cmd.yaw_ccw)
            return cmd
        return HOVER

    def _advance_phase(self) -> None:
        alt = self.dynamics.altitude_m
        if self.phase is VehiclePhase.TAKING_OFF:
            if (
                abs(self.takeoff_height_m - alt) < self.config.takeoff_tolerance_m
                and abs(self.dynamics.climb_rate_mps) < TAKEOFF_SETTLED_RATE_MPS
            ):
                self._set_phase(VehiclePhase.FLYING, f"at {alt:.3f} m")
        elif self.phase in (VehiclePhase.FLYING, VehiclePhase.LANDING) and alt <= 0.0:
            landed = self.phase is VehiclePhase.LANDING
            self._touch_down("landed" if landed else "touched the floor")

    def _touch_down(self, why: str) -> None:
        self.dynamics.rest_on_floor()
        self.wind.calm()
        self.armed = False
        self._landed_at_s = self.time_s
        self._set_phase(VehiclePhase.LANDED, f"{why}; disarmed")

    def _on_link_event(self, event: LinkEvent) -> None:
        if not self.airborne:
            return
        self._log(event.value, "")
        if event is LinkEvent.STICK_LOST:
            self.failsafes["stick_lost"] += 1
        elif event is LinkEvent.GCS_LOST:
            self.failsafes["gcs_lost"] += 1
            if self.phase is not VehiclePhase.LANDING:
                self._set_phase(VehiclePhase.LANDING, "failsafe: no ground-station heartbeat")

    def _check_battery(self) -> None:
        fs = self.config.failsafe
        if (
            fs.battery_enabled
            and not self._battery_failsafe_done
            and self.airborne
            and self.battery.remaining_pct < fs.battery_land_pct
        ):
            self._battery_failsafe_done = True
            self.failsafes["battery_low"] += 1
            if self.phase is not VehiclePhase.LANDING:
                self._set_phase(
                    VehiclePhase.LANDING, f"failsafe: battery below {fs.battery_land_pct} %")

    def _set_phase(self, phase: VehiclePhase, detail: str) -> None:
        self.phase = phase
        self._log(phase.value, detail)

    def _log(self, kind: str, detail: str) -> None:
        if len(self.events) < MAX_EVENTS:
            self.events.append(Event(round(self.time_s, 6), kind, detail))

    # ----- inputs ----------------------------------------------------------------------------

    def set_stick(self, command: Command) -> bool:
        """The latest normalized command, held from the next step. False (and counted) if bad."""
        values = (command.forward, command.left, command.up, command.yaw_ccw)
        if not all(math.isfinite(v) and -1.0 <= v <= 1.0 for v in values):
            self.rejected_sticks += 1
            return False
        self.stick = command
        self.watchdog.note_stick(self.time_s)
        return True

    def note_gcs_heartbeat(self) -> None:
        """The ground station is alive (a MAVLink GCS HEARTBEAT, or a link's equivalent)."""
        self.watchdog.note_heartbeat(self.time_s)

    def arm(self) -> CommandOutcome:
        if self.armed:
            return CommandOutcome(CommandVerdict.ACCEPTED, "already armed")
        low = self.config.failsafe.battery_land_pct
        if self.config.failsafe.battery_enabled and self.battery.remaining_pct < low:
            return CommandOutcome(CommandVerdict.DENIED, f"battery below {low} %")
        self.armed = True
        self._log("armed", "")
        return CommandOutcome(CommandVerdict.ACCEPTED, "armed")

    def disarm(self, *, force: bool = False) -> CommandOutcome:
        if not self.armed:
            return CommandOutcome(CommandVerdict.ACCEPTED, "already disarmed")
        if self.airborne and not force:
            return CommandOutcome(
                CommandVerdict.TEMPORARILY_REJECTED, "airborne: land first (or force)")
        if self.airborne:
            self.crashed = True
            self._touch_down("forced disarm in the air: fell")
        else:
            self.armed = False
            self._log("disarmed", "")
        return CommandOutcome(CommandVerdict.ACCEPTED, "disarmed")

    def takeoff(self, height_m: float | None = None) -> CommandOutcome:
        """Climb to `height_m` (None: the configured take-off height)."""
        height = self.takeoff_height_m if height_m is None else height_m
        if not (
            math.isfinite(height) and MIN_TAKEOFF_HEIGHT_M <= height <= self.config.max_altitude_m
        ):
            return CommandOutcome(
                CommandVerdict.DENIED,
                f"take-off height {height} m outside [{MIN_TAKEOFF_HEIGHT_M}, "
                f"{self.config.max_altitude_m}] m",
            )
        if not self.armed:
            return CommandOutcome(CommandVerdict.TEMPORARILY_REJECTED, "disarmed: arm first")
        if self.phase is VehiclePhase.TAKING_OFF:
            self.takeoff_height_m = height
            return CommandOutcome(CommandVerdict.ACCEPTED, "taking off")
        if self.phase is not VehiclePhase.LANDED:
            return CommandOutcome(
                CommandVerdict.TEMPORARILY_REJECTED, f"already {self.phase.value}")
        low = self.config.failsafe.battery_land_pct
        if self.config.failsafe.battery_enabled and self.battery.remaining_pct < low:
            return CommandOutcome(CommandVerdict.DENIED, f"battery below {low} %")
        self.takeoff_height_m = height
        self.took_off = True
        self._battery_failsafe_done = False
        self._set_phase(VehiclePhase.TAKING_OFF, f"to {height:.2f} m")
        return CommandOutcome(CommandVerdict.ACCEPTED, "taking off")

    def land(self) -> CommandOutcome:
        if self.phase is VehiclePhase.LANDED:
            return CommandOutcome(CommandVerdict.ACCEPTED, "on the floor")
        if self.phase is not VehiclePhase.LANDING:
            self._set_phase(VehiclePhase.LANDING, "commanded")
        return CommandOutcome(CommandVerdict.ACCEPTED, "landing")

    # ----- outputs ---------------------------------------------------------------------------

    @property
    def airborne(self) -> bool:
        return self.phase is not VehiclePhase.LANDED

    @property
    def state(self) -> KinematicState:
        """The true kinematic state now."""
        return self._state

    @property
    def pose(self) -> Pose:
        return self._state.pose

    @property
    def mission_complete(self) -> bool:
        """Landed and disarmed after a flight for `mission_end_after_landed_s`."""
        return (
            self.took_off
            and self.phase is VehiclePhase.LANDED
            and not self.armed
            and self.time_s - self._landed_at_s >= self.config.mission_end_after_landed_s
        )

    def measure_flow(self) -> FlowMeasurement:
        return self.sensors.flow(self._state, airborne=self.airborne and self.pose.z_m > 0.0)

    def measure_attitude(self) -> AttitudeMeasurement:
        return self.sensors.attitude(self._state)

    def scan_range(self) -> RangeScan | None:
        return None if self.range_sensor is None else self.range_sensor.scan(
            self.pose, self.time_s)

    def capture_frame(self) -> Frame | None:
        """The bottom camera's frame now (None: no camera, or this frame was dropped)."""
        return None if self.camera is None else self.camera.capture(self.time_s, self.pose)

    def trajectory(self) -> list[TrajectoryPoint]:
        return list(self.truth.trajectory)

    def truth_sample(self) -> dict[str, Any]:
        """The true state now, as published on `sim/<vehicle>/truth`."""
        s, p = self._state, self._state.pose
        return {
            "t_s": round(self.time_s, 6),
            "x_m": p.x_m,
            "y_m": p.y_m,
            "z_m": p.z_m,
            "roll_rad": p.roll_rad,
            "pitch_rad": p.pitch_rad,
            "yaw_rad": p.yaw_rad,
            "vx_mps": s.vx_mps,
            "vy_mps": s.vy_mps,
            "vz_mps": s.vz_mps,
            "phase": self.phase.value,
            "armed": self.armed,
            "clearance_m": self.truth.clearance_m
            if math.isfinite(self.truth.clearance_m)
            else None,
            "in_collision": self.truth.in_collision,
            "collisions": len(self.truth.collisions),
            "battery_pct": round(self.battery.remaining_pct, 3),
            "moving_obstacles": [
                {"x_m": b.x_min_m, "y_m": b.y_min_m, "width_m": b.x_max_m - b.x_min_m,
                 "depth_m": b.y_max_m - b.y_min_m}
                for b in self.world.moving_boxes_at(self.time_s)
            ],
        }

    def score(self) -> dict[str, Any]:
        """The flight scored on the truth (JSON-ready)."""
        return {
            "schema": SCORE_SCHEMA,
            "scenario": self.scenario.name,
            "scenario_file": str(self.scenario.source),
            "vehicle": self.config.vehicle,
            "seed": self.seed,
            "sim_time_s": round(self.time_s, 6),
            "took_off": self.took_off,
            "phase": self.phase.value,
            "armed": self.armed,
            "crashed": self.crashed,
            **self.truth.summary(),
            "battery_remaining_pct": round(self.battery.remaining_pct, 3),
            "failsafes": dict(self.failsafes),
            "rejected_sticks": self.rejected_sticks,
            "events": [{"t_s": e.t_s, "kind": e.kind, "detail": e.detail} for e in self.events],
        }
