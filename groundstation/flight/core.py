"""The flight core, the per-tick state machine: `FlightCore.step(TickInputs) -> TickOutput`.

It flies the scenario's mission (`scenario.Mission`: start, goal, altitude). Time is an
argument, nothing here waits, reads a clock or does I/O (the planner's run time is measured
with the `plan_timer` the runtime passes; by default none; with `plan_beside` a plan is asked
for in the output and answered in a later input, the drone holding meanwhile), so the same
object runs under the
asyncio loop in real time and in lockstep tests, with identical results for identical inputs.
Each step returns a frozen `TickSnapshot` of the tick beside what to do; `summary()` says how
the flight ended. The runtime reads nothing else of it.

    CHECKS --fresh telemetry, frames, battery--> TAKEOFF --flying--> ALTITUDE
    CHECKS --found in the air, a fresh pose--> ALTITUDE (held where it is; without a fresh
           pose in fix_land_after_s, or found landing by itself: LANDING)
    ALTITUDE --at altitude, a fresh tile fix--> plan --> FOLLOW (or NO_PATH)
    FOLLOW --a sensed obstacle in the path's corridor--> re-plan --> FOLLOW (or NO_PATH)
    FOLLOW --a moving obstacle's prediction meets the path--> re-plan around it, or hold
           while none clears it (flight/traffic.py), then on
    FOLLOW --arrived--> HOVER --arrival_hover_s--> LANDING --landed--> LANDED
    FOLLOW --no nearer the goal for stuck_after_s--> NO_PATH (no re-plans until a new goal)
    NO_PATH (a plan that failed) --sensed cells seen empty again--> re-plan --> FOLLOW
    NO_PATH --no_path_land_after_s--> LANDING;  any airborne phase --safety LAND--> LANDING
    any supervised phase --the plant parts from eq. (1) (flight/health.py)--> HOVER for
           abort_hover_s --> LANDING (`model_mismatch`)
    with an `Experiment` (flight/experiment.py): ALTITUDE --ready--> FOLLOW holding its point,
           each axis's signal added to the hold command --over--> LANDING (`experiment_done`)
    operator: goal (re-plan to it), land (LANDING), abort (ABORT: hold, then LANDING),
              kill (LANDING with the motors stopped: the link's emergency)

The altitude phase holds the mission's start point (take-off lets the drone drift) and
plans once the drone is level, localized and in free space. NO_PATH (the planner found no
path, or the drone made no progress along it), ABORT and the arrival HOVER hold the point
where they began with the follower: an active position hold, never the last command.

Each tick: the telemetry samples feed the estimator (dead reckoning), the tile fixes correct
it, the range sweeps go into the obstacle map (placed with the pose of when they were taken);
then the phase decides the command. While airborne the safety supervisor (the reliability
plan's rules) is assessed every tick and overrides the command: HOLD (no horizontal command,
the altitude loop keeps the altitude), HOVER (an all-zero command), LAND. While a HOLD or a
HOVER lasts the path follower runs blind (no pose), so its reference waits for the drone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from itertools import pairwise

from groundstation.control.follower import FollowerStatus, PathFollower
from groundstation.control.params import ControlParams
from groundstation.control.path import WaypointPath
from groundstation.control.plant import PlantParams
from groundstation.control.polyline import Polyline
from groundstation.control.speed_profile import Clearance, sample_arcs_m
from groundstation.flight.estimator import Estimate, PoseEstimator
from groundstation.flight.events import EventKind, FlightEvent
from groundstation.flight.experiment import Experiment
from groundstation.flight.health import HealthMonitor
from groundstation.flight.moving import MovingObstacle
from groundstation.flight.navigator import (
    DesignedPath,
    Navigator,
    PathReason,
    PlanAnswer,
    PlanRequest,
    PlanTimer,
    no_timer,
)
from groundstation.flight.params import FlightParams
from groundstation.flight.peers import PeerTracker
from groundstation.flight.safety import (
    LOSS_REASONS,
    Action,
    Geofence,
    SafetySupervisor,
    Verdict,
)
from groundstation.flight.tick_io import (
    AIRBORNE,
    ActionResult,
    FixReport,
    FlightSummary,
    ObstacleUpdate,
    Phase,
    Request,
    TickInputs,
    TickOutput,
    TickSnapshot,
    Tracked,
)
from groundstation.flight.traffic import Traffic
from groundstation.planning.moving_obstacles import Conflict, predicted_track
from groundstation.planning.params import PlannerParams
from groundstation.scenario import Scenario
from groundstation.types import (
    HOVER,
    Command,
    FlightState,
    OperatorAbort,
    OperatorCommand,
    OperatorGoal,
    OperatorKill,
    OperatorLand,
    Telemetry,
)

SUPERVISED = frozenset({Phase.ALTITUDE, Phase.FOLLOW, Phase.HOVER, Phase.NO_PATH, Phase.ABORT})
"""The phases the loop flies (`_supervised_command`), where eq. (1) is watched."""
_COMMAND_FIELD = {"x": "forward", "y": "left", "altitude": "up", "yaw": "yaw_ccw"}
ACCEPTS_GOALS = frozenset({Phase.CHECKS, Phase.TAKEOFF, Phase.ALTITUDE, Phase.FOLLOW,
                           Phase.HOVER, Phase.NO_PATH})
_NAN_XY = (math.nan, math.nan)
CLEARANCE_SPACING_M = 0.05  # the room to stop is sampled this often along a path
REJECTION_EVERY_S = 5.0  # the same rejected peer payload is told at most this often
STUCK_PROGRESS_M = 0.3  # this much nearer the goal is progress (stuck_after_s)


@dataclass(slots=True)
class FlightCounters:
    """What the core dropped or replaced (the reliability plan's "drop and count")."""

    telemetry_used: int = 0
    telemetry_rejected: int = 0  # non-finite values
    fixes_used: int = 0
    fixes_none: int = 0  # frames without a tile read
    fixes_rejected: int = 0  # non-finite, or refused by the estimator
    ranges_used: int = 0
    ranges_ignored: int = 0  # no fresh pose to place them with
    nan_commands: int = 0  # a non-finite controller output, sent as HOVER
    peers_rejected: int = 0  # other vehicles' payloads the bus refused

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class FlightCore:
    """One flight of one scenario. Call `step` once per control tick."""

    def __init__(self, scenario: Scenario, params: FlightParams, control: ControlParams,
                 plant: PlantParams, planner: PlannerParams, *, start_s: float,
                 plan_timer: PlanTimer = no_timer, plan_beside: bool = False,
                 experiment: Experiment | None = None, vehicle: str = "") -> None:
        self.scenario = scenario
        # An identification experiment flown in place of the planned path (flight/experiment.py)
        self.experiment = experiment
        self._experiment_s: float | None = None  # when it began
        self._excited = -1  # the index of the axis under way, -1 holding between axes
        # Plans asked for in the output and answered in a later tick's inputs, the drone
        # holding its position meanwhile, or flying on while a re-plan's old path is clear
        # ahead (`replan_lead_m`); the runtime designs them in a worker thread.
        self.plan_beside = plan_beside
        self._pending: PlanRequest | None = None
        # a re-plan is pending and the old path ahead is clear: flown on meanwhile
        self._flying_on = False
        self._asked: PlanRequest | None = None  # this tick's request
        # The nearest the drone came to the goal, and when it last came `STUCK_PROGRESS_M`
        # nearer; `_stuck` once it gave up on the goal (`MissionParams.stuck_after_s`).
        self._nearest_m = math.inf
        self._nearer_s = start_s
        self._stuck = False
        self.params = params
        self.control = control
        self.plant = plant
        self.start_s = start_s
        self.estimator = PoseEstimator(params.estimator)
        self.navigator = Navigator(scenario, planner, params.obstacle_map, plan_timer=plan_timer)
        # Other vehicles (heard on the bus) and range tracks: what moves (flight/traffic.py).
        self.peers = PeerTracker()
        self.traffic = Traffic(vehicle, params.traffic.moving(control.follower.body_radius_m,
                                                              planner.safety_margin_m),
                               params.traffic)
        self._moving: tuple[MovingObstacle, ...] = ()
        self._rejections_told: dict[str, float] = {}  # a rejection's message: last told
        room, margin = scenario.room, params.safety.geofence_margin_m
        self.fence = Geofence(room.x_min_m + margin, room.x_max_m - margin,
                              room.y_min_m + margin, room.y_max_m - margin)
        # The velocity against eq. (1) while the loop flies (the supervised phases).
        self.health = HealthMonitor(params.safety, plant.x, plant.y)
        self._mismatch_s: float | None = None  # when the plant parted from its model
        self.counters = FlightCounters()
        self.phase = Phase.CHECKS
        self.outcome: str | None = None  # how the mission ended (set once)
        self.reached = False  # arrived at the current goal
        self.supervisor: SafetySupervisor | None = None  # from take-off on
        self.follower: PathFollower | None = None  # from the altitude phase on
        self.telemetry: Telemetry | None = None  # the newest finite sample
        self._found_airborne_s: float | None = None  # in the air at the checks: since when
        # The tick that last took a finite sample: telemetry is stale when the stream stops,
        # not when it runs late (a 150 ms link delay is no failsafe; reliability plan, R7).
        self._telemetry_heard_s = -math.inf
        self.status: FollowerStatus | None = None
        self.verdict = Verdict(Action.NONE, ())
        self.takeoff_s: float | None = None
        self.landed_s: float | None = None
        self._phase_since_s = start_s
        self._events: list[FlightEvent] = []
        self._estimate: Estimate | None = None  # at this tick's time, once fixes are in
        self._obstacle_revision = 0
        self._request: Request | None = None
        self._path_changed = False
        self._obstacles_changed = False
        self._space_freed = False  # this tick's sweeps emptied occupied cells of the map
        self._done = False
        self._link_connected = True
        self._path_length_m = 0.0
        # A loss of pose or link (`LOSS_REASONS`) or a hold without a fresh pose: hover until the
        # estimate is fresh again, then hold there and decide (`_recover`).
        self._recovering = False

    # ---- the tick -------------------------------------------------------------------------

    def step(self, inputs: TickInputs) -> TickOutput:
        """One control tick at `inputs.now_s`."""
        now = inputs.now_s
        self._events, self._request, self._asked = [], None, None
        self._path_changed = self._obstacles_changed = self._space_freed = False
        self._link(inputs.link_connected, now)
        self._absorb_telemetry(inputs)
        newest_fix_s = self._absorb_fixes(inputs.fixes)
        # The estimator changes only with telemetry and fixes: one estimate serves the tick.
        self._estimate = self.estimator.estimate(now)
        for result in inputs.actions:
            self._on_action(result, now)
        for operator in inputs.commands:
            self._on_operator(operator, now)
        self.peers.update(inputs.peers)
        self._peer_rejections(inputs.peer_rejections, now)
        peers = self.peers.moving(now)
        for answer in inputs.plans:
            self._on_plan(answer, now)
        self._absorb_ranges(inputs, peers)
        self._moving = (*peers, *self.navigator.tracks(now))
        command = self._act(inputs, now)
        if command is not None and not command.is_finite():
            self.counters.nan_commands += 1
            command = HOVER
        if command is not None and self.phase in SUPERVISED:
            self.health.command(now, command.forward, command.left)
        else:
            self.health.reset()  # the autopilot flies (take-off, landing): not eq. (1)
        return TickOutput(
            command=command,
            request=self._request,
            events=tuple(self._events),
            path_changed=self._path_changed,
            newest_fix_capture_s=newest_fix_s,
            done=self._done,
            snapshot=self._snapshot(now, inputs),
            plan=self._asked,
        )

    def goal_problem(self, goal: OperatorGoal) -> str | None:
        """Why an operator goal cannot be flown now (the bus's goal check), or None."""
        if self.phase not in ACCEPTS_GOALS or self._done:
            return f"the mission is in phase {self.phase.value}: no new goals"
        return self.navigator.goal_problem(goal.x_m, goal.y_m)

    @property
    def airborne(self) -> bool:
        return self.phase in AIRBORNE

    @property
    def done(self) -> bool:
        return self._done

    @property
    def replans(self) -> int:
        """Re-plans for sensed obstacles so far."""
        return sum(1 for p in self.navigator.paths if p.reason == "replan")

    def summary(self) -> FlightSummary:
        """How the flight stands (at its end: how it ended)."""
        return FlightSummary(
            start_s=self.start_s, outcome=self.outcome, reached=self.reached, phase=self.phase,
            replans=self.replans, takeoff_t_s=self._since_start(self.takeoff_s),
            landed_t_s=self._since_start(self.landed_s), counters=self.counters.as_dict(),
            estimator_rejected=self.estimator.rejected,
            map_hits_ignored=self.navigator.obstacle_map.ignored)

    def _since_start(self, time_s: float | None) -> float | None:
        return None if time_s is None else time_s - self.start_s

    # ---- inputs ---------------------------------------------------------------------------

    def _peer_rejections(self, rejections: Sequence[str], now: float) -> None:
        """A rejected peer payload is an event; the same one again (a peer publishing no
        pose before its first fix, at every tick) at most every REJECTION_EVERY_S."""
        for why in rejections:
            self.counters.peers_rejected += 1
            if now - self._rejections_told.get(why, -math.inf) >= REJECTION_EVERY_S:
                self._rejections_told[why] = now
                self._event(now, "peer", f"rejected: {why}")

    def _link(self, connected: bool, now: float) -> None:
        if connected != self._link_connected:
            self._link_connected = connected
            self._event(now, "link", "link restored" if connected else "link lost")

    def _absorb_telemetry(self, inputs: TickInputs) -> None:
        for sample in inputs.telemetry:
            values = (sample.time_s, sample.roll_rad, sample.pitch_rad, sample.yaw_rad,
                      sample.altitude_m, sample.vx_body_mps, sample.vy_body_mps, sample.vz_mps)
            if not all(map(math.isfinite, values)):
                self.counters.telemetry_rejected += 1
                continue
            self.counters.telemetry_used += 1
            self.estimator.on_telemetry(sample.time_s, sample.vx_body_mps, sample.vy_body_mps,
                                        sample.yaw_rad)
            if self.phase in SUPERVISED:
                self.health.velocity(sample.time_s, sample.vx_body_mps, sample.vy_body_mps)
            if self.supervisor is not None:
                self.supervisor.observe_telemetry(inputs.now_s)
            self.telemetry = sample
            self._telemetry_heard_s = inputs.now_s

    def _absorb_fixes(self, fixes: Sequence[FixReport]) -> float | None:
        newest: float | None = None
        for report in fixes:
            fix = report.fix
            ok = False
            if fix is None:
                self.counters.fixes_none += 1
            elif self.estimator.on_fix(report.capture_time_s, fix.x_m, fix.y_m, fix.yaw_rad,
                                       fix.quality):
                ok = True
                self.counters.fixes_used += 1
                newest = report.capture_time_s if newest is None else max(newest,
                                                                            report.capture_time_s)
            else:
                self.counters.fixes_rejected += 1
            if self.supervisor is not None and math.isfinite(report.capture_time_s):
                self.supervisor.observe_fix(report.capture_time_s, ok)
        return newest

    def _absorb_ranges(self, inputs: TickInputs, peers: Sequence[MovingObstacle]) -> None:
        sensing = self.phase in (Phase.ALTITUDE, Phase.FOLLOW, Phase.HOVER, Phase.NO_PATH)
        estimate = self._estimate
        freed = self.navigator.obstacle_map.freed
        for sweep in inputs.ranges:
            pose = self.estimator.pose_at(sweep.time_s)
            if not sensing or estimate is None or not estimate.fresh or pose is None:
                self.counters.ranges_ignored += 1
                continue
            self.counters.ranges_used += 1
            turn = self.estimator.turn_rate_at(sweep.time_s)
            if self.navigator.sense(pose, sweep, peers, turn):
                self._obstacles_changed = True
        self._space_freed = self.navigator.obstacle_map.freed > freed

    def _on_action(self, result: ActionResult, now: float) -> None:
        if result.kind == "takeoff":
            if self.phase is not Phase.TAKEOFF:
                return  # a take-off that ended after an abort: the landing goes on
            if result.ok:
                self.supervisor = SafetySupervisor(self.params.safety, self.fence, now)
                self._hold(self.scenario.mission.start)
                self._enter(Phase.ALTITUDE, now, "flying: climbing to "
                            f"{self.scenario.mission.altitude_m:g} m")
            else:
                self._event(now, "failsafe", f"take-off failed: {result.message}")
                self._land(now, "takeoff_failed")
        elif result.kind == "emergency":
            if not result.ok:
                self._event(now, "failsafe", f"emergency stop not confirmed: {result.message}")
            self._finish(now, "motors stopped" if result.ok else "emergency stop not confirmed")
        elif self.phase is Phase.LANDING:
            if not result.ok:
                self._event(now, "failsafe", f"landing not confirmed: {result.message}")
            self._finish(now, "landed" if result.ok else "landing not confirmed")

    def _on_operator(self, command: OperatorCommand, now: float) -> None:
        if isinstance(command, OperatorGoal):
            problem = self.goal_problem(command)
            if problem is not None:
                self._event(now, "command", f"goal refused: {problem}",
                            {"request_id": command.request_id})
                return
            goal = (command.x_m, command.y_m)
            details = {"x_m": command.x_m, "y_m": command.y_m, "request_id": command.request_id}
            if goal == self.navigator.goal and self.phase in (Phase.FOLLOW, Phase.HOVER):
                # Flying to it, or there: a repeated goal (a flood of them, R16) is no reason
                # to stop and plan again.
                self._event(now, "command", f"goal ({command.x_m:g}, {command.y_m:g}) "
                            "unchanged", details)
                return
            self.navigator.goal = goal
            self.reached = False
            self._event(now, "command", f"new goal ({command.x_m:g}, {command.y_m:g})", details)
            if self.phase in (Phase.FOLLOW, Phase.HOVER, Phase.NO_PATH):
                self._plan(now, "goal")
        elif isinstance(command, OperatorLand):
            self._event(now, "command", "land", {"request_id": command.request_id})
            if self.phase is Phase.CHECKS:
                self._finish(now, "landed by the operator before take-off", "operator_land")
            elif self.phase not in (Phase.LANDING, Phase.LANDED):
                self._land(now, "reached" if self.reached else "operator_land")
        elif isinstance(command, OperatorAbort):
            self._event(now, "command", "abort", {"request_id": command.request_id})
            if self.phase is Phase.CHECKS:
                self._finish(now, "aborted before take-off", "aborted")
            elif self.phase is Phase.TAKEOFF:
                self._land(now, "aborted")
            elif self.phase not in (Phase.LANDING, Phase.LANDED, Phase.ABORT):
                self.outcome = "aborted"
                self._hold_position()
                self._enter(Phase.ABORT, now, "aborted by the operator: holding, then landing")
        elif isinstance(command, OperatorKill):
            # Flight termination, confirmed on the bus: the link's emergency stop, in the air too.
            self._event(now, "command", "kill", {"request_id": command.request_id})
            if self.phase is Phase.CHECKS:
                self._finish(now, "killed before take-off", "killed")
            elif self.phase is not Phase.LANDED:
                self.outcome = "killed"
                self._request = "emergency"
                self._enter(Phase.LANDING, now, "killed by the operator: motors stopped")

    # ---- the phases -----------------------------------------------------------------------

    def _act(self, inputs: TickInputs, now: float) -> Command | None:
        if self._pilot_in_control(now):
            return None
        m = self.params.mission
        if (self.takeoff_s is not None and self.phase in AIRBORNE - {Phase.LANDING}
                and now - self.takeoff_s > m.mission_timeout_s):
            self._event(now, "failsafe", f"mission longer than {m.mission_timeout_s:g} s")
            self._land(now, "timeout")
        self._vehicle_on_its_own(now)
        phase = self.phase
        if phase is Phase.CHECKS:
            self._checks(inputs, now)
            # Zero sticks for a vehicle found in the air: never a command from before.
            return None if self._found_airborne_s is None else HOVER
        if phase in (Phase.TAKEOFF, Phase.LANDING):
            return HOVER  # the autopilot flies these; zero sticks keep its watchdog fed
        if phase is Phase.LANDED:
            return None
        return self._supervised_command(now)

    def _pilot_in_control(self, now: float) -> bool:
        """A hand-over: the link saw a mode change it did not ask for (a pilot switched modes
        on the RC). From then on the ground station sends nothing and decides nothing (no
        failsafe of its own: the pilot flies); the flight is logged until the vehicle reports
        it is on the ground or its telemetry stops. Flying it again is a new flight. A vehicle
        that is landing (its own failsafe's LAND, or the pilot's) is followed down instead
        (`_vehicle_on_its_own`)."""
        sample = self.telemetry
        if self.phase is not Phase.HANDED_OVER:
            if (sample is None or not sample.handed_over
                    or self.phase in (Phase.LANDING, Phase.LANDED)
                    or sample.flight_state is FlightState.LANDING):
                return False
            self.outcome = self.outcome or "handed_over"
            self._event(now, "handover", "the vehicle was taken over (a mode change the "
                        "ground station did not ask for): no more commands")
            self._enter(Phase.HANDED_OVER, now, "the pilot flies the vehicle")
        s = self.params.safety
        if sample is not None and sample.flight_state is FlightState.LANDED:
            self._finish(now, "the vehicle reports it is on the ground")
        elif now - self._telemetry_heard_s > s.telemetry_land_after_s:
            self._finish(now, "the vehicle's telemetry stopped after the hand-over")
        return True

    def _vehicle_on_its_own(self, now: float) -> None:
        """The vehicle's own failsafe (link loss, battery) lands it: follow it, and end the
        mission once it reports it is on the ground."""
        sample = self.telemetry
        if (sample is None or self._telemetry_stale(now)
                or self.phase in (Phase.CHECKS, Phase.TAKEOFF, Phase.LANDED)):
            return
        state = sample.flight_state
        if state is FlightState.LANDED:
            if self.phase is not Phase.LANDING:
                self._event(now, "failsafe", "the vehicle landed by itself")
            self._finish(now, "the vehicle reports it is on the ground",
                         "vehicle_landed" if self.phase is not Phase.LANDING else None)
        elif state is FlightState.LANDING and self.phase is not Phase.LANDING:
            self._event(now, "failsafe", "the vehicle is landing by itself")
            if self.outcome is None:
                self.outcome = "vehicle_failsafe"
            self._enter(Phase.LANDING, now, f"landing ({self.outcome}), by the vehicle")

    def _checks(self, inputs: TickInputs, now: float) -> None:
        m = self.params.mission
        problems = []
        sample = self.telemetry
        if sample is not None and not self._telemetry_stale(now) and sample.flight_state in (
                FlightState.FLYING, FlightState.TAKING_OFF, FlightState.LANDING):
            self._found_airborne(sample.flight_state, now)
            return
        if sample is None or self._telemetry_stale(now):
            problems.append("no fresh telemetry")
        elif sample.battery_pct is not None and sample.battery_pct < m.min_battery_pct:
            problems.append(f"battery {sample.battery_pct:g} % < {m.min_battery_pct:g} %")
        if inputs.frames_received == 0:
            problems.append("no camera frames")
        if not inputs.link_connected:
            problems.append("link not connected")
        if not problems:
            self.takeoff_s = now
            self._request = "takeoff"
            self._enter(Phase.TAKEOFF, now, "checks passed: taking off")
        elif now - self._phase_since_s > m.checks_timeout_s:
            self._event(now, "failsafe", "pre-flight checks failed: " + ", ".join(problems))
            self._finish(now, "checks failed: " + ", ".join(problems), "checks_failed")

    def _found_airborne(self, state: FlightState, now: float) -> None:
        """The vehicle is in the air before any take-off (a restarted ground station):
        nothing from before is flown. Landing by itself, it is followed down. Otherwise it
        hovers until the pose is fresh, then is held where it is and planned for from there
        (the altitude phase); with no fresh pose within `fix_land_after_s` it is landed."""
        if state is FlightState.LANDING:
            self.takeoff_s = now
            self._event(now, "failsafe", "found landing by itself: following it down")
            self._land(now, "vehicle_failsafe")
            return
        if self._found_airborne_s is None:
            self._found_airborne_s = now
            self._event(now, "failsafe", "found in the air: hovering until the pose is fresh")
        estimate = self._estimate
        if estimate is not None and estimate.fresh:
            self.takeoff_s = now
            self.supervisor = SafetySupervisor(self.params.safety, self.fence, now)
            here = (estimate.x_m, estimate.y_m)
            self._hold(here)
            self._enter(Phase.ALTITUDE, now, f"taken over in the air at ({here[0]:.2f}, "
                        f"{here[1]:.2f}): holding there", {"x_m": here[0], "y_m": here[1]})
        elif now - self._found_airborne_s >= self.params.safety.fix_land_after_s:
            self.takeoff_s = now
            self._event(now, "failsafe", "found in the air, no fresh pose within "
                        f"{self.params.safety.fix_land_after_s:g} s: landing")
            self._land(now, "takeover_no_fix")

    def _supervised_command(self, now: float) -> Command:
        """ALTITUDE, FOLLOW, HOVER, NO_PATH, ABORT: the follower under the safety supervisor."""
        m = self.params.mission
        estimate = self._estimate
        if self.phase is Phase.FOLLOW and self.experiment is None and not self._recovering:
            self._watch_progress(now)
        if self.phase is Phase.FOLLOW and not self._recovering and self._pending is None \
                and self._mismatch_s is None and self._obstacles_changed \
                and self.status is not None \
                and self.navigator.blocked(self.status.previous_waypoint):
            self._plan(now, "replan")
        if self.phase is Phase.NO_PATH and self._space_freed and not self._recovering \
                and self._pending is None and self.experiment is None:
            self._plan(now, "replan")  # what blocked the plan may have gone
        if self._flying_on and estimate is not None and (
                self._pending is None or self._blocked_ahead((estimate.x_m, estimate.y_m))):
            self._flying_on = False  # answered, or the old path's clear lead is used up
            if self._pending is not None:
                self._hold((estimate.x_m, estimate.y_m))
        if self.phase is Phase.FOLLOW and not self._recovering and self._pending is None \
                and self._mismatch_s is None and self.experiment is None:
            self._give_way(now)
        if not self._recovering and self._pending is None and self.experiment is None and (
                self.phase in (Phase.HOVER, Phase.NO_PATH)
                or (self.phase is Phase.FOLLOW and self.traffic.held_s is not None)):
            self._step_aside(now)
        verdict = self._assess(now, estimate)
        if verdict.action is Action.LAND:
            self._land(now, "failsafe_" + verdict.reasons[0])
            return HOVER
        if self._model_mismatch(now):
            return HOVER
        if LOSS_REASONS.intersection(verdict.reasons):
            self._recovering = True
        elif self._recovering and verdict.action is Action.NONE:
            self._recover(now)
        if self._recovering:
            return HOVER  # never the path or the command from before the failsafe
        if self.phase is Phase.FOLLOW and "no_progress" in verdict.reasons:
            self._no_path(now, "no progress along the path")
        command = self._follow(estimate, blind=verdict.action >= Action.HOLD)
        phase, since = self.phase, now - self._phase_since_s
        if phase is Phase.FOLLOW and self.experiment is not None:
            command = self._excite(now, command)
        elif phase is Phase.ALTITUDE:
            self._altitude(now, estimate, verdict)
        elif phase is Phase.FOLLOW and self._pending is None and self.status is not None \
                and self.status.arrived and self.traffic.held_s is None:
            self.reached = True
            goal = self.navigator.goal
            self._enter(Phase.HOVER, now, f"arrived at ({goal[0]:g}, {goal[1]:g})")
        elif phase is Phase.HOVER and since >= m.arrival_hover_s:
            self._land(now, "reached")
        elif phase is Phase.NO_PATH and since >= m.no_path_land_after_s:
            self._land(now, "no_path")
        elif phase is Phase.ABORT and since >= m.abort_hover_s:
            self._land(now, "aborted")
        if self.phase is Phase.LANDING or verdict.action is Action.HOVER:
            return HOVER
        if verdict.action is Action.HOLD:
            # No horizontal motion; the altitude loop keeps the altitude while it has
            # fresh telemetry to act on.
            fresh = "telemetry_stale" not in verdict.reasons
            return Command(up=command.up if fresh else 0.0)
        return command

    def _excite(self, now: float, hold: Command) -> Command:
        """The experiment's signal under way on top of the hold command; its end lands."""
        assert self.experiment is not None and self._experiment_s is not None
        step = self.experiment.at(now - self._experiment_s)
        index, value = step if step is not None else (-1, 0.0)
        if index != self._excited:
            if self._excited >= 0:
                axis = self.experiment.signals[self._excited].axis
                self._event(now, "excitation", f"excitation of {axis} done",
                            {"axis": axis, "end": True})
            if index >= 0:
                axis = self.experiment.signals[index].axis
                self._event(now, "excitation", f"exciting {axis}",
                            {"axis": axis, "end": False})
            self._excited = index
        if step is None:
            self._land(now, "experiment_done")
            return hold
        if index < 0:
            return hold
        field = _COMMAND_FIELD[self.experiment.signals[index].axis]
        total = min(max(getattr(hold, field) + value, -1.0), 1.0)
        return replace(hold, **{field: total})

    def _model_mismatch(self, now: float) -> bool:
        """The plant parted from eq. (1) (`flight.health`): the loop tuned on it is not to
        be trusted, not even to hold a position. HOVER (the vehicle's own hold) for
        `abort_hover_s`, then LAND."""
        if self._mismatch_s is None:
            report = self.health.report()
            if not self.params.safety.model_check or self._recovering or not report.mismatch:
                return False
            self._mismatch_s = now
            self._event(now, "model_mismatch", "the plant parts from its model: velocity "
                        f"prediction error {report.error_rms_mps:.2f} m/s RMS against "
                        f"{report.motion_rms_mps:.2f} m/s predicted change, response "
                        f"{report.response_gain:.2f} of the model's, "
                        f"{report.unexplained_rms_mps:.2f} m/s unexplained: hovering, then "
                        "landing", {"error_rms_mps": report.error_rms_mps,
                                    "motion_rms_mps": report.motion_rms_mps,
                                    "response_gain": report.response_gain,
                                    "unexplained_rms_mps": report.unexplained_rms_mps,
                                    "phase": self.phase.value})
        if now - self._mismatch_s >= self.params.mission.abort_hover_s:
            self._land(now, "model_mismatch")
        return True

    def _altitude(self, now: float, estimate: Estimate | None, verdict: Verdict) -> None:
        m = self.params.mission
        sample = self.telemetry
        level = (sample is not None and abs(sample.altitude_m - self.scenario.mission.altitude_m)
                 <= m.altitude_tolerance_m)
        if (level and estimate is not None and estimate.fresh and verdict.action is Action.NONE
                and self._pending is None and self.navigator.free(estimate.x_m, estimate.y_m)):
            if self.experiment is None:
                self._plan(now, "plan")
            else:
                self._experiment_s = now
                self._hold(self.experiment.hold_xy_m)
                self._enter(Phase.FOLLOW, now, "experiment: holding "
                            f"({self.experiment.hold_xy_m[0]:g}, "
                            f"{self.experiment.hold_xy_m[1]:g}) between the axes' signals")
        elif now - self._phase_since_s > m.altitude_timeout_s:
            why = "no tile fix" if estimate is None or not estimate.fresh else "altitude"
            self._event(now, "failsafe", f"altitude phase timed out ({why})")
            self._land(now, "no_fix" if why == "no tile fix" else "altitude_not_reached")

    def _assess(self, now: float, estimate: Estimate | None) -> Verdict:
        assert self.supervisor is not None  # created when the take-off succeeded
        # A hover by order is no lack of progress.
        moving = self.phase is Phase.FOLLOW and not self._recovering and self._remaining_m() > (
            self.params.mission.settle_radius_m)
        if self.status is not None and self.phase is Phase.FOLLOW:
            self.supervisor.observe_progress(now, self.status.progress * self._path_length_m)
        x, y = (estimate.x_m, estimate.y_m) if estimate is not None else _NAN_XY
        verdict = self.supervisor.assess(now, x, y, moving=moving)
        if verdict.action != self.verdict.action:
            what = verdict.action.name.lower()
            message = (f"{what}: {', '.join(verdict.reasons)}" if verdict.action is not Action.NONE
                       else f"resumed (was {self.verdict.action.name.lower()}: "
                            f"{', '.join(self.verdict.reasons)})")
            self._event(now, "failsafe", message, {"action": what,
                                                   "reasons": list(verdict.reasons)})
        self.verdict = verdict
        return verdict

    def _remaining_m(self) -> float:
        """Path length still ahead of the drone's projection."""
        if self.status is None:
            return math.inf
        return (1.0 - self.status.progress) * self._path_length_m

    def _follow(self, estimate: Estimate | None, *, blind: bool) -> Command:
        assert self.follower is not None  # created when the take-off succeeded
        sample = self.telemetry
        altitude = sample.altitude_m if sample is not None else math.nan
        climb = sample.vz_mps if sample is not None else None
        if estimate is None or blind:
            yaw = estimate.yaw_rad if estimate is not None else (
                sample.yaw_rad if sample is not None else math.nan)
            command, self.status = self.follower.update(_NAN_XY, yaw, _NAN_XY, altitude,
                                                        climb_rate_mps=climb)
        else:
            command, self.status = self.follower.update(
                (estimate.x_m, estimate.y_m), estimate.yaw_rad,
                (estimate.vx_mps, estimate.vy_mps), altitude, climb_rate_mps=climb,
                velocity_age_s=estimate.time_s - sample.time_s if sample is not None else 0.0)
        return command

    def _hold(self, point: tuple[float, float]) -> None:
        """The follower holds `point` (clipped to the geofence) at the mission altitude: no
        path remains to measure progress along."""
        hold = WaypointPath((self.fence.clip(*point),), self.scenario.mission.altitude_m,
                            self.params.mission.cruise_speed_mps)
        if self.follower is None:
            self.follower = PathFollower(hold, self.control, self.plant)
        else:
            self.follower.replace_path(hold)
        self.status = None
        self._path_length_m = 0.0

    def _watch_progress(self, now: float) -> None:
        """Give up on a goal the drone has come no nearer to for `stuck_after_s`: NO_PATH,
        which lands in `no_path_land_after_s` unless the operator sends a new goal."""
        estimate = self._estimate
        if estimate is None or not estimate.fresh:
            return
        goal = self.navigator.goal
        remaining_m = math.dist((estimate.x_m, estimate.y_m), goal)
        if remaining_m <= self._nearest_m - STUCK_PROGRESS_M:
            self._nearest_m, self._nearer_s = remaining_m, now
        stuck_after_s = self.params.mission.stuck_after_s
        if now - self._nearer_s >= stuck_after_s:
            self._stuck = True
            self._pending = None
            self.traffic.held_s = None
            self._no_path(now, f"no {STUCK_PROGRESS_M:g} m nearer ({goal[0]:g}, {goal[1]:g}) "
                          f"in {stuck_after_s:g} s")

    def _plan(self, now: float, reason: PathReason) -> None:
        if reason in ("plan", "goal"):  # a goal to come nearer to, from here
            self._nearest_m, self._nearer_s, self._stuck = math.inf, now, False
        elif self._stuck:
            return
        estimate = self._estimate
        if estimate is None or not estimate.fresh:
            self._no_path(now, "no fresh pose to plan from")
            return
        start = (estimate.x_m, estimate.y_m)
        self.navigator.moving_boxes = self.traffic.boxes(self._moving, now, start,
                                                         self.navigator.goal)
        if reason == "traffic":
            self.traffic.planned_s = now
        if self.plan_beside:
            self._pending = self._asked = self.navigator.request(start, now - self.start_s,
                                                                 reason)
            self._flying_on = reason == "replan" and not self._blocked_ahead(start)
            if not self._flying_on:
                self._hold(start)  # where the drone is, while the plan is designed
            return
        self._planned(now, self.navigator.plan(start, now - self.start_s, reason), reason, start)

    def _blocked_ahead(self, at: tuple[float, float]) -> bool:
        """Whether a sensed obstacle is on the old path within `replan_lead_m` ahead."""
        from_waypoint = self.status.previous_waypoint if self.status is not None else 0
        return self.navigator.blocked_ahead(at, from_waypoint,
                                            self.params.mission.replan_lead_m)

    def _on_plan(self, answer: PlanAnswer, now: float) -> None:
        """A plan designed beside the tick: flown if it is the one asked for last and the
        mission still wants it (an abort, a landing or a newer request make it stale)."""
        if answer.request is not self._pending:
            return
        self._pending = None
        if self.phase not in (Phase.ALTITUDE, Phase.FOLLOW, Phase.HOVER, Phase.NO_PATH):
            return
        request = answer.request
        self._planned(now, self.navigator.accept(answer), request.reason, request.start)

    def _planned(self, now: float, designed: DesignedPath | None, reason: PathReason,
                 start: tuple[float, float]) -> None:
        if self.navigator.moving_boxes and self._held_for_traffic(now, designed):
            return
        if designed is None:
            plan = self.navigator.last_plan
            why = f"{plan.outcome}: {plan.reason}" if plan is not None else "no plan"
            self._no_path(now, why)
            return
        self._fly_path(designed)
        self.reached = False
        details = {"revision": designed.revision, "reason": reason,
                   "waypoints": len(designed.waypoints), "plan_ms": round(designed.plan_ms, 3),
                   "x_m": start[0], "y_m": start[1]}
        if reason == "replan":
            self._event(now, "replan", f"re-planned around a sensed obstacle (path "
                        f"{designed.revision})", details)
        elif reason == "traffic":
            self._event(now, "peer", "re-planned around the predictions of "
                        f"{', '.join(o.key for o in self._moving)} (path {designed.revision})",
                        details)
        if self.phase is not Phase.FOLLOW:
            self._enter(Phase.FOLLOW, now, f"path {designed.revision} ({reason}): "
                        f"{len(designed.waypoints)} waypoints", details)

    def _fly_path(self, designed: DesignedPath) -> None:
        assert self.follower is not None
        self.follower.replace_path(WaypointPath(designed.waypoints,
                                                self.scenario.mission.altitude_m,
                                                self.params.mission.cruise_speed_mps),
                                   self._clearance(designed.waypoints))
        self.status = None
        self.traffic.held_s = None
        self._path_length_m = _length_m(designed.waypoints)
        self._path_changed = True
        if self.supervisor is not None:
            self.supervisor.reset_progress()  # progress is measured along this path now

    def _give_way(self, now: float) -> None:
        """FOLLOW among things that move (flight/traffic.py): re-plan around their
        predictions on a conflict (rate-limited), hold when one is imminent; held, try again
        every `replan_every_s` until a path is clear of them."""
        traffic, estimate = self.traffic, self._estimate
        if estimate is None or not estimate.fresh:
            return
        if traffic.held_s is not None:
            if traffic.may_plan(now):
                self._plan(now, "traffic")
            return
        conflict = self._conflict(now)
        if conflict is None:
            return
        if traffic.may_plan(now):
            self._plan(now, "traffic")
        elif traffic.imminent(conflict):
            self._hold_for(now, conflict)

    def _step_aside(self, now: float) -> None:
        """Standing still (held for traffic, hovering, no path) with a prediction coming at
        the drone: hold a place out of its way instead (flight/traffic.py), at most once
        every `replan_every_s`."""
        estimate = self._estimate
        if not self._moving or estimate is None or not estimate.fresh \
                or not self.traffic.may_step(now):
            return
        at = (estimate.x_m, estimate.y_m)
        place = self.traffic.step_aside(at, self.params.mission.cruise_speed_mps, self._moving,
                                        now, self.navigator.segment_check())
        if place is None:
            return
        self.traffic.stepped_s = now
        self._hold(place)
        if self.supervisor is not None:
            self.supervisor.reset_progress()  # held by design: no lack of progress
        self._event(now, "peer", f"stepping aside to ({place[0]:.2f}, {place[1]:.2f}) out of "
                    "the way of what moves", {"x_m": place[0], "y_m": place[1]})

    def _conflict(self, now: float, waypoints: tuple[tuple[float, float], ...] | None = None,
                  ) -> Conflict | None:
        """The soonest conflict over the horizon of the path still ahead (of `waypoints`,
        by default the current path from the drone's projection on it)."""
        estimate = self._estimate
        if not self._moving or estimate is None:
            return None
        if waypoints is None:
            path, status = self.navigator.path, self.status
            if path is None or status is None:
                return None
            waypoints = path.waypoints[status.previous_waypoint + 1:]
        return self.traffic.conflict(((estimate.x_m, estimate.y_m), *waypoints),
                                     self.params.mission.cruise_speed_mps, self._moving, now)

    def _held_for_traffic(self, now: float, designed: DesignedPath | None) -> bool:
        """A plan among moving obstacles: hold instead of flying it when it found no path
        or its path meets a prediction soon (and stay in FOLLOW, where `_give_way` tries
        again), True; False when the path is to be flown."""
        conflict = None if designed is None else self._conflict(now, designed.waypoints)
        if designed is not None and not self.traffic.imminent(conflict):
            return False
        if conflict is None:
            plan = self.navigator.last_plan
            why = f"no path clear of {', '.join(o.key for o in self._moving)}" + (
                f" ({plan.outcome})" if plan is not None else "")
        else:
            why = f"{conflict.key} in {conflict.in_s:.2f} s"
        self._hold_for(now, why)
        return True

    def _hold_for(self, now: float, why: Conflict | str) -> None:
        """Hold where the drone is for things that move, until a path is clear of them."""
        if isinstance(why, Conflict):
            why = f"{why.key} in {why.in_s:.2f} s"
        if self.traffic.held_s is None:
            self._hold_position()
            self.traffic.held_s = now
            self._event(now, "peer", f"holding: {why}")
        if self.phase is not Phase.FOLLOW:
            self._enter(Phase.FOLLOW, now, f"holding for moving obstacles ({why})")

    def _clearance(self, waypoints: tuple[tuple[float, float], ...]) -> Clearance:
        """The room to stop along `waypoints`, from the map as it is now."""
        line = Polyline(waypoints)
        arcs = sample_arcs_m(line, CLEARANCE_SPACING_M)
        room = self.navigator.body_clearance_m(line.points_at(arcs),
                                               self.control.follower.body_radius_m)
        return Clearance(tuple(float(a) for a in arcs), tuple(float(c) for c in room))

    def _no_path(self, now: float, why: str) -> None:
        self._event(now, "failsafe", f"NO_PATH: {why}: hovering")
        if self.phase is not Phase.NO_PATH:
            self._hold_position()
            self._enter(Phase.NO_PATH, now, f"no path ({why})")

    def _hold_position(self) -> None:
        """Hold where the drone is, as the estimate says; without a fresh one, hover until
        there is one (`_recover` sets the hold then)."""
        estimate = self._estimate
        if estimate is not None and estimate.fresh:
            self._hold((estimate.x_m, estimate.y_m))
        else:
            self._recovering = True
            self._path_length_m = 0.0

    def _recover(self, now: float) -> None:
        """The failsafe is over: once the pose is fresh, hold where the drone is, then decide.
        A mission under way re-plans from here (failing that, NO_PATH lands it); the other
        phases go on from the hold (altitude plans, hover and abort land)."""
        estimate = self._estimate
        if estimate is None or not estimate.fresh:
            return
        self._recovering = False
        self._hold((estimate.x_m, estimate.y_m))
        if self.supervisor is not None:
            self.supervisor.reset_progress()
        self._event(now, "failsafe", "recovered: holding the current pose",
                    {"x_m": estimate.x_m, "y_m": estimate.y_m, "phase": self.phase.value})
        if self.phase in (Phase.FOLLOW, Phase.NO_PATH):
            self._plan(now, "recover")

    def _land(self, now: float, outcome: str) -> None:
        if self.phase in (Phase.LANDING, Phase.LANDED):
            return
        if self.outcome is None:
            self.outcome = outcome
        self._request = "land"
        self._enter(Phase.LANDING, now, f"landing ({self.outcome})")

    def _finish(self, now: float, why: str, outcome: str | None = None) -> None:
        if self.outcome is None:
            self.outcome = outcome or "landed"
        self.landed_s = now
        self._done = True
        self._enter(Phase.LANDED, now, why)

    def _enter(self, phase: Phase, now: float, message: str,
               details: Mapping[str, object] | None = None) -> None:
        if phase is not Phase.FOLLOW:
            self.traffic.held_s = None
        self.phase = phase
        self._phase_since_s = now
        self._event(now, "phase", f"{phase.value}: {message}",
                    {"phase": phase.value, **(details or {})})

    def _event(self, now: float, kind: EventKind, message: str,
               details: Mapping[str, object] | None = None) -> None:
        self._events.append(FlightEvent(now - self.start_s, kind, message, dict(details or {})))

    def _telemetry_stale(self, now: float) -> bool:
        s = self.params.safety
        return now - self._telemetry_heard_s > s.telemetry_stale_periods / s.telemetry_rate_hz

    # ---- the snapshot ---------------------------------------------------------------------

    def _snapshot(self, now: float, inputs: TickInputs) -> TickSnapshot:
        navigator = self.navigator
        obstacles = None
        if self._obstacles_changed:
            self._obstacle_revision += 1
            obstacles = ObstacleUpdate(self._obstacle_revision, navigator.known, navigator.sensed)
        return TickSnapshot(
            now_s=now, start_s=self.start_s, phase=self.phase, verdict=self.verdict,
            telemetry=self.telemetry, telemetry_samples=len(inputs.telemetry),
            fixes=tuple(inputs.fixes), ranges=len(inputs.ranges), estimate=self._estimate,
            path=navigator.path, goal=navigator.goal,
            follower=self.status if self.phase in (Phase.FOLLOW, Phase.HOVER) else None,
            obstacles=obstacles,
            moving=tuple(Tracked(o, predicted_track(o, now, self.traffic.moving))
                         for o in self._moving))


def _length_m(waypoints: tuple[tuple[float, float], ...]) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1])
               for a, b in pairwise(waypoints))
