"""The flight runtime: the 15 Hz control tick on absolute deadlines, driving the pure
`FlightCore` (groundstation.flight).

    core = await FlightRuntime(...).run()

`run()` connects the link (its own connect timeout, and a wall-clock bound around it), then
one `asyncio.TaskGroup` owns every task:

- pumps: `link.telemetry()`, `link.frames()`, `link.ranges()` into bounded mailboxes
  (telemetry and ranges drop-oldest, frames latest-value; all counted);
- the localization worker (real time, `localization = "thread"`): the newest frame is read
  in a worker thread (`asyncio.to_thread`), so a slow frame never delays a tick (with the
  camera-locked tick, about one frame a period: the others are counted); in lockstep
  (`"inline"`) the tick reads it itself, so results do not depend on thread timing;
- the camera feed (`camera_feed.py`, `[runtime.zenoh] camera_rate_hz`): when a shot is due,
  the worker encodes the frame it read as JPEG in its thread after handing the fix over, and
  publishes it on the bus's `camera` key and into flight.mcap (inline: the tick, after its
  command and its timing);
- the link requests the core asks for (take-off, land), each bounded by its timeout;
- the other vehicles' states heard on the bus (`Bus.peers`), polled by each tick for the
  core's peers (flight/peers.py);
- the control tick itself, when its `TickSchedule` (tick_schedule.py) says: as soon as a
  new fix is ready, about one period after the last tick (`[runtime] tick = "camera"`), the
  plain grid t0 + k T when fixes stop, or always the grid (`"deadline"`); never `sleep(T)`,
  so errors never add up; lateness, overruns and skipped deadlines are counted against
  each tick's own due time. Each tick gathers what arrived,
  steps the core, sends its command, starts its request, then builds everything else from
  the step's output alone (its `TickSnapshot`): the bus payloads (state every tick, path and
  obstacles on change, events), the flight log's records and the live view (`TickView`).
  The runtime never reads the core's state; the `end` record comes from `core.summary()`.

Stopping is deterministic: when the flight is done the pumps are cancelled and awaited.
On any exception while the drone may be in the air, the runtime sends HOVER and then asks
the link to land before re-raising, so the drone is never left on its last command.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import sys
import time
from collections import deque
from collections.abc import AsyncIterator, Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from groundstation.bus import schema
from groundstation.control.params import ControlParams
from groundstation.control.plant import PlantParams
from groundstation.errors import GroundstationError, LinkTimeoutError
from groundstation.flight.core import FlightCore
from groundstation.flight.events import FlightEvent
from groundstation.flight.experiment import Experiment
from groundstation.flight.navigator import PlanAnswer, PlanRequest, design
from groundstation.flight.tick_io import (
    AIRBORNE,
    ActionResult,
    FixReport,
    FlightSummary,
    Phase,
    Request,
    TickInputs,
    TickOutput,
    TickSnapshot,
)
from groundstation.localization.fix import Fix
from groundstation.localization.localizer import Localizer
from groundstation.mailbox import Mailbox
from groundstation.planning.params import PlannerParams
from groundstation.ports import Bus, Clock, CommandInbox, DroneLink, PeerInbox, VisionSink
from groundstation.runtime.flight_log import FlightLogWriter
from groundstation.runtime.params import RuntimeParams
from groundstation.runtime.records import (
    LOG_SCHEMA,
    event_record,
    log_failure_event,
    obstacles_record,
    path_record,
    scenario_snapshot,
    tick_record,
)
from groundstation.runtime.tick_schedule import tick_schedule
from groundstation.runtime.tick_stats import TickStats
from groundstation.scenario import Scenario
from groundstation.types import (
    HOVER,
    CameraFrame,
    OperatorCommand,
    RangeReading,
    Telemetry,
)

if TYPE_CHECKING:
    from groundstation.runtime.camera_feed import CameraFeed, CameraShot

log = logging.getLogger(__name__)

T = TypeVar("T")
Localize = Callable[[CameraFrame, Telemetry | None], Fix | None]
"""Reads one camera frame (with the telemetry nearest its capture) into a tile fix, or None."""

# The GIL: a thread that gave it up for a system call (the tick sending its command, the
# worker its frame) gets it back at most this long after asking, however long another
# thread's Python work runs (a re-plan); CPython's default is 5 ms, a tail on every tick.
GIL_SWITCH_S = 0.001
WALL_GRACE_S = 2.0  # a link call gets its own timeout plus this, on the wall clock
TELEMETRY_HISTORY = 64  # samples kept to find the attitude at a frame's capture
START_QUALITY = 0.1  # the mission's start as a position, before the first tile fix


def tile_localizer(localizer: Localizer) -> Localize:
    """`Localizer.locate` as a `Localize`: the altitude, roll and pitch from telemetry. An
    altitude below the lowest the detector reads at (on the floor, taking off) is not given:
    the tiles' apparent size then sets the scale."""
    lowest_m = localizer.params.min_altitude_m

    def locate(frame: CameraFrame, telemetry: Telemetry | None) -> Fix | None:
        if telemetry is None:
            return localizer.locate(frame.image)
        altitude = telemetry.altitude_m if telemetry.altitude_m >= lowest_m else None
        return localizer.locate(frame.image, altitude_m=altitude,
                                roll_rad=telemetry.roll_rad, pitch_rad=telemetry.pitch_rad)

    return locate


@dataclass(frozen=True, slots=True)
class TickView:
    """What one tick looked like, for a live display: the core's snapshot and the loop's
    own figures."""

    snapshot: TickSnapshot
    figures: schema.TickFigures

    @property
    def t_s(self) -> float:
        return self.snapshot.t_s

    @property
    def phase(self) -> Phase:
        return self.snapshot.phase


class FlightRuntime:
    """One flight of `scenario` over `link`, ticking on `clock`."""

    def __init__(
        self,
        scenario: Scenario,
        *,
        link: DroneLink,
        clock: Clock,
        localize: Localize,
        params: RuntimeParams,
        control: ControlParams,
        plant: PlantParams,
        planner: PlannerParams,
        bus: Bus | None = None,
        log_writer: FlightLogWriter | None = None,
        inline_localization: bool | None = None,
        header: Mapping[str, object] | None = None,
        on_tick: Callable[[TickView], None] | None = None,
        experiment: Experiment | None = None,
        camera: CameraFeed | None = None,
        wall_limits: bool = True,
    ) -> None:
        self.scenario = scenario
        # Link calls bounded on the wall clock too (a link that hangs); not in a lockstep
        # fleet, whose virtual time may run slower than the wall's.
        self._wall_limits = wall_limits
        self.link = link
        self.clock = clock
        self.params = params
        self.control = control
        self.plant = plant
        self.planner = planner
        self.bus = bus
        self.log_writer = log_writer
        self._localize = localize
        self._inline = (params.localization == "inline" if inline_localization is None
                        else inline_localization)
        self._header = dict(header or {})
        # once: a Protocol's isinstance is slow, and the link does not change
        self._vision_sink = link if isinstance(link, VisionSink) else None
        self._on_tick = on_tick
        self._experiment = experiment  # flown in place of the mission's path (identification)
        self._camera = camera
        self._to_shoot: tuple[CameraFrame, Fix | None, Telemetry | None] | None = None  # inline
        self._start_s = 0.0
        self.period_s = control.loop_period_s
        self.stats = TickStats()
        self._schedule = tick_schedule(params.tick, clock, self.period_s,
                                       early_s=params.tick_early_s, slew_s=params.tick_slew_s,
                                       grace_s=params.tick_grace_s)
        # "camera": the worker reads frames about one period apart, not each one (CPU)
        self._locate_spacing_s = (self.period_s - params.tick_early_s
                                  if params.tick == "camera" else 0.0)
        self._phase = Phase.CHECKS  # as of the last tick
        self._fixed = False  # a tile fix came (the start position is no longer sent)
        self._telemetry: Mailbox[Telemetry] = Mailbox("telemetry", params.telemetry_buffer)
        self._frames: Mailbox[CameraFrame] = Mailbox.latest_value("frames")
        self._ranges: Mailbox[RangeReading] = Mailbox("ranges", params.range_buffer)
        self._fixes: Mailbox[FixReport] = Mailbox("fixes", 4)
        self._history: deque[Telemetry] = deque(maxlen=TELEMETRY_HISTORY)
        self._inbox: CommandInbox | None = None
        self._peers: PeerInbox | None = None  # the other vehicles' states, from the bus
        self._moving_shown = False  # the last `moving` published had something in it
        self._action: asyncio.Task[None] | None = None
        self._results: list[ActionResult] = []
        self._plans: list[PlanAnswer] = []  # designed beside the tick, for the next one
        self.localization_errors = 0
        self.frames_not_located = 0  # taken by the worker but too soon after the last one
        self.skipped_ticks = 0
        self.link_counters: Mapping[str, int] = {}

    # ---- the whole flight -----------------------------------------------------------------

    async def run(self) -> FlightCore:
        """Connect, fly the mission to its end, disconnect. Returns the finished core."""
        async with contextlib.AsyncExitStack() as stack:
            wall_s = self.params.connect_timeout_s + WALL_GRACE_S
            try:
                async with asyncio.timeout(self._wall(wall_s)):
                    await stack.enter_async_context(self.link)
            except LinkTimeoutError:
                raise  # the link's own, which says what it heard
            except TimeoutError:
                raise LinkTimeoutError(f"no drone connected within {wall_s:g} s") from None
            core = FlightCore(self.scenario, self.params, self.control, self.plant,
                              self.planner, start_s=self.clock.now_s(),
                              plan_timer=time.perf_counter, plan_beside=not self._inline,
                              experiment=self._experiment, vehicle=self.params.vehicle)
            self._start_s = core.start_s
            self._write(self._header_record(), force=True)
            if self.bus is not None:
                self._inbox = self.bus.serve_commands(self.params.vehicle, core.goal_problem)
                self._peers = self.bus.peers(self.params.vehicle, self.scenario.room)
            switch_s = sys.getswitchinterval()
            sys.setswitchinterval(min(switch_s, GIL_SWITCH_S))
            try:
                await self._run_tasks(core)
            except BaseException as exc:
                await self._make_safe("interrupted" if isinstance(
                    exc, asyncio.CancelledError | KeyboardInterrupt) else "failed")
                if isinstance(exc, BaseExceptionGroup) and len(exc.exceptions) == 1:
                    raise exc.exceptions[0] from None  # one failure: say which, plainly
                raise
            finally:
                sys.setswitchinterval(switch_s)
                self.link_counters = dict(self.link.counters)
                self._write(self._end_record(core.summary()), force=True)
        return core

    async def _run_tasks(self, core: FlightCore) -> None:
        """The pumps, the localization worker and the tick loop, in one task group."""
        async with asyncio.TaskGroup() as group:
            pumps = [
                group.create_task(self._pump(self.link.telemetry(), self._telemetry,
                                             self._history.append), name="telemetry"),
                group.create_task(self._pump(self.link.frames(), self._frames,
                                             self._frame_ready if self._inline else None),
                                  name="frames"),
                group.create_task(self._pump(self.link.ranges(), self._ranges), name="ranges"),
            ]
            if not self._inline:
                pumps.append(group.create_task(self._localization_worker(), name="localize"))
            await self._tick_loop(core, group)
            for task in [*pumps, *([self._action] if self._action is not None else [])]:
                task.cancel()

    async def _make_safe(self, what: str) -> None:
        """The loop failed or was interrupted: if the drone may be flying, hover and land."""
        if self._phase not in AIRBORNE:
            return
        log.error("flight loop %s in phase %s: hovering and landing", what, self._phase.value)
        self.link.send_command(HOVER)
        land_s = self.params.mission.land_timeout_s
        try:
            async with asyncio.timeout(self._wall(land_s + WALL_GRACE_S)):
                await self.link.land(timeout=land_s)
        except (GroundstationError, TimeoutError, OSError) as exc:
            log.error("emergency landing not confirmed: %s", exc)

    def _wall(self, bound_s: float) -> float | None:
        """`asyncio.timeout`'s delay for a link call: `bound_s`, or none without wall limits."""
        if not self._wall_limits:
            return None
        return bound_s

    # ---- tasks ----------------------------------------------------------------------------

    @staticmethod
    async def _pump(stream: AsyncIterator[T], box: Mailbox[T],
                    also: Callable[[T], None] | None = None) -> None:
        async for item in stream:
            box.put(item)
            if also is not None:
                also(item)

    def _frame_ready(self, frame: CameraFrame) -> None:
        self._schedule.ready(self.clock.now_s())

    async def _localization_worker(self) -> None:
        located_s = -float("inf")  # capture time of the last frame read
        while True:
            frame = await self._frames.take()
            if frame.capture_time_s < located_s + self._locate_spacing_s:
                self.frames_not_located += 1
                continue
            located_s = frame.capture_time_s
            telemetry = self._telemetry_at(frame.capture_time_s)
            report = await asyncio.to_thread(self._read, frame, telemetry)
            self._fixes.put(report)
            self._schedule.ready(self.clock.now_s())
            camera = self._camera
            if camera is not None and camera.due(frame.capture_time_s):
                # after the fix is handed over, and in the thread: the JPEG delays no tick
                shot = await asyncio.to_thread(camera.shoot, frame, report.fix, telemetry)
                self._show(shot)

    def _read(self, frame: CameraFrame, telemetry: Telemetry | None) -> FixReport:
        """One frame localized, timed where it runs (in the worker thread: its decoding and
        detection, not the hops between the threads)."""
        began = time.perf_counter()
        fix = self._locate(frame, telemetry)
        return FixReport(frame.capture_time_s, frame.sequence, fix,
                         (time.perf_counter() - began) * 1000.0)

    def _locate(self, frame: CameraFrame, telemetry: Telemetry | None) -> Fix | None:
        try:
            return self._localize(frame, telemetry)
        except Exception:  # the vision task never dies of a frame (reliability plan, R4)
            self.localization_errors += 1
            if self.localization_errors == 1:
                log.exception("localization failed on frame %d", frame.sequence)
            return None

    def _telemetry_at(self, time_s: float) -> Telemetry | None:
        """The sample received nearest to `time_s` (the attitude when a frame was taken)."""
        if not self._history:
            return None
        return min(self._history, key=lambda t: abs(t.time_s - time_s))

    async def _run_action(self, kind: Request) -> None:
        m = self.params.mission
        timeout_s = m.takeoff_timeout_s if kind == "takeoff" else m.land_timeout_s
        calls = {"takeoff": self.link.takeoff, "land": self.link.land,
                 "emergency": self.link.emergency}
        call = calls[kind]
        try:
            async with asyncio.timeout(self._wall(timeout_s + WALL_GRACE_S)):
                await call(timeout=timeout_s)
        except (GroundstationError, OSError) as exc:
            self._results.append(ActionResult(kind, False, str(exc)))
        except TimeoutError:
            self._results.append(ActionResult(kind, False, f"no answer in {timeout_s:g} s"))
        else:
            self._results.append(ActionResult(kind, True))

    # ---- the tick -------------------------------------------------------------------------

    async def _tick_loop(self, core: FlightCore, group: asyncio.TaskGroup) -> None:
        clock = self.clock
        while True:
            slot = await self._schedule.next_tick()
            start = clock.now_s()
            self.skipped_ticks += slot.skipped
            began = time.perf_counter()
            inputs = self._gather(start)
            out = core.step(inputs)
            if out.command is not None:  # first: everything else can wait, the drone not
                self.link.send_command(out.command)
            sent_s = clock.now_s()
            self._pass_on(inputs)
            self._phase = out.snapshot.phase
            self._carry_out(out, group)
            compute_ms = (time.perf_counter() - began) * 1000.0
            latency_ms = (None if out.newest_fix_capture_s is None
                          else (sent_s - out.newest_fix_capture_s) * 1000.0)
            overran = clock.now_s() > slot.end_by_s
            self.stats.add(compute_ms, latency_ms, overruns=int(overran))
            figures = self.stats.figures()
            if self._to_shoot is not None and self._camera is not None:
                self._show(self._camera.shoot(*self._to_shoot))  # lockstep: after the timing
            if self.bus is not None:
                self._publish("state", schema.state_payload(schema.state_report(
                    out.snapshot, vehicle=self.params.vehicle, unix_time_s=time.time(),
                    link_connected=self.link.connected, figures=figures,
                    body_radius_m=self.control.follower.body_radius_m)))
            # Flushed with each tick (one write a tick, to the OS, no fsync): a kill -9
            # loses at most the tick under way, within R10's 100 ms.
            self._write({**tick_record(out), "timing": {
                "compute_ms": compute_ms, "lateness_ms": (start - slot.due_s) * 1000.0,
                "latency_ms": latency_ms, "overrun": overran, "skipped": slot.skipped}},
                force=True)
            if self._on_tick is not None:
                self._on_tick(TickView(out.snapshot, figures))
            if out.done:
                return

    async def _design(self, request: PlanRequest) -> None:
        """A re-plan costs more than a tick: it runs in a worker thread, the core holds the
        drone meanwhile and gets the answer at the first tick after it is done."""
        answer = await asyncio.to_thread(design, request, time.perf_counter)
        # Appended after the await: `self._plans.append(await ...)` would bind the list the
        # next tick may already have taken (and replaced), and the answer would be lost.
        self._plans.append(answer)

    def _gather(self, now_s: float) -> TickInputs:
        if self._inline:
            frames = self._frames.drain()
            fixes, self._to_shoot = [], None
            if frames:
                telemetry = self._telemetry_at(frames[-1].capture_time_s)
                fixes = [self._read(frames[-1], telemetry)]
                if self._camera is not None and self._camera.due(frames[-1].capture_time_s):
                    self._to_shoot = frames[-1], fixes[0].fix, telemetry
        else:
            fixes = self._fixes.drain()
        commands: list[OperatorCommand] = []
        while self._inbox is not None and (command := self._inbox.poll()) is not None:
            commands.append(command)
        results, self._results = self._results, []
        plans, self._plans = self._plans, []
        peers, rejections = self._peers.poll(now_s) if self._peers is not None else ((), ())
        return TickInputs(
            peers=peers,
            peer_rejections=rejections,
            plans=plans,
            now_s=now_s,
            telemetry=self._telemetry.drain(),
            fixes=fixes,
            ranges=self._ranges.drain(),
            commands=commands,
            actions=results,
            frames_received=self._frames.received,
            link_connected=self.link.connected,
        )

    def _carry_out(self, out: TickOutput, group: asyncio.TaskGroup) -> None:
        if out.request is not None:
            if self._action is not None and not self._action.done():
                self._action.cancel()  # a landing supersedes a take-off still running
            self._action = group.create_task(self._run_action(out.request),
                                             name=f"link-{out.request}")
        if out.plan is not None:
            group.create_task(self._design(out.plan), name=f"plan-{out.plan.number}")
        for event in out.events:
            self._emit(event)
        tick = out.snapshot
        if out.path_changed and tick.path is not None:
            path = tick.path
            self._write(path_record(path))
            self._publish("path", schema.path_payload(
                vehicle=self.params.vehicle, time_s=path.time_s, revision=path.revision,
                reason=path.reason, waypoints=path.waypoints, goal=path.goal))
        if tick.obstacles is not None:
            obstacles = tick.obstacles
            self._write(obstacles_record(tick.t_s, obstacles))
            self._publish("obstacles", schema.obstacles_payload(
                vehicle=self.params.vehicle, time_s=tick.t_s, revision=obstacles.revision,
                inflation_m=self.planner.safety_margin_m, known=obstacles.known,
                sensed=obstacles.sensed))
        if tick.moving or self._moving_shown:  # and once empty when nothing is left
            self._publish("moving", schema.moving_payload(
                vehicle=self.params.vehicle, time_s=tick.t_s, now_s=tick.now_s,
                tracked=[(t.obstacle, t.track) for t in tick.moving]))
            self._moving_shown = bool(tick.moving)

    def _pass_on(self, inputs: TickInputs) -> None:
        """What the link, not the core, acts on: the positions for a vehicle that estimates
        its own (`VisionSink`)."""
        if self._vision_sink is not None:
            self._send_positions(self._vision_sink, inputs)

    def _send_positions(self, sink: VisionSink, inputs: TickInputs) -> None:
        """Every tile fix; before the first one, on the ground and while taking off, the
        mission's start (where the drone was put down, trusted as a poor fix): the camera
        reads no tile from the floor, and the autopilot needs a position to arm in its
        position modes (ArduPilot GUIDED, PX4 OFFBOARD)."""
        fixes = [(r.capture_time_s, r.fix) for r in inputs.fixes if r.fix is not None]
        for time_s, fix in fixes:
            sink.send_position(time_s, fix.x_m, fix.y_m, fix.altitude_m, fix.yaw_rad, fix.quality)
        self._fixed = self._fixed or bool(fixes)
        if self._fixed or self._phase not in (Phase.CHECKS, Phase.TAKEOFF) or not self._history:
            return
        latest = self._history[-1]
        x_m, y_m = self.scenario.mission.start
        sink.send_position(inputs.now_s, x_m, y_m, latest.altitude_m, latest.yaw_rad,
                           START_QUALITY)

    # ---- outputs --------------------------------------------------------------------------

    def _show(self, shot: CameraShot | None) -> None:
        """A camera shot on the bus and to the feed's recorder (flight.mcap)."""
        if shot is None or self._camera is None:  # not due, or a broken frame
            return
        time_s = shot.capture_time_s - self._start_s
        if self._camera.record is not None:
            self._camera.record(time_s, shot)
        self._publish("camera", schema.camera_payload(
            vehicle=self.params.vehicle, time_s=time_s, unix_time_s=time.time(),
            sequence=shot.sequence, width_px=shot.width_px, height_px=shot.height_px,
            jpeg_base64=shot.jpeg_base64, fix=shot.fix, tiles=shot.tiles))

    def _emit(self, event: FlightEvent) -> None:
        self._write(event_record(event))
        self._publish("events", schema.event_payload(
            vehicle=self.params.vehicle, time_s=event.time_s, unix_time_s=time.time(),
            kind=event.kind, message=event.message, details=event.details))

    def _publish(self, topic: schema.Topic, payload: Mapping[str, object]) -> None:
        if self.bus is not None:
            self.bus.publish(schema.topic_key(self.params.vehicle, topic), payload)

    def _write(self, record: Mapping[str, Any], *, force: bool = False) -> None:
        writer = self.log_writer
        if writer is None:
            return
        now = time.monotonic()  # the 100 ms flush is about losing records, so wall time
        writer.append(record, now)
        if force:
            writer.flush(now)
        if (failure := writer.new_failure()) is not None:  # the flight goes on (R15)
            event = log_failure_event(float(record.get("t_s") or 0.0), failure)
            writer.append(event_record(event), now, pin=True)
            self._publish("events", schema.event_payload(
                vehicle=self.params.vehicle, time_s=event.time_s, unix_time_s=time.time(),
                kind=event.kind, message=event.message, details=event.details))

    def _header_record(self) -> dict[str, Any]:
        return {
            "kind": "header", "t_s": 0.0, "schema": LOG_SCHEMA,
            "vehicle": self.params.vehicle,
            "unix_time_s": time.time(),
            "tick_rate_hz": self.control.loop_rate_hz,
            "localization": "inline" if self._inline else "thread",
            "scenario": scenario_snapshot(self.scenario),
            "runtime": dataclasses.asdict(self.params),
            "planner": dataclasses.asdict(self.planner),
            **self._header,
        }

    def _end_record(self, summary: FlightSummary) -> dict[str, Any]:
        now = self.clock.now_s()
        counters: dict[str, int] = {
            **summary.counters,
            **self._telemetry.counters(), **self._frames.counters(),
            **self._ranges.counters(), **self._fixes.counters(),
            "localization_errors": self.localization_errors,
            "frames_not_located": self.frames_not_located,
            "skipped_ticks": self.skipped_ticks,
            "estimator_rejected": summary.estimator_rejected,
            "map_hits_ignored": summary.map_hits_ignored,
        }
        if self.bus is not None:
            counters.update({f"bus_{k}": v for k, v in self.bus.counters.items()})
        return {
            "kind": "end", "t_s": now - summary.start_s,
            "outcome": summary.outcome, "reached": summary.reached,
            "phase": summary.phase.value, "replans": summary.replans,
            "takeoff_t_s": summary.takeoff_t_s,
            "landed_t_s": summary.landed_t_s,
            "counters": counters,
            "link_counters": dict(self.link_counters),
        }
