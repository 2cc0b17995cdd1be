"""The emulator inside the ground station's process: what `groundstation fly` assembles for
`sim://`.

Lockstep (`LockstepEmulator`, `groundstation fly --fast`): no sockets. The ground station's
`DroneLink` is the loopback pair's link end (`groundstation.link.loopback`: connect timeout,
link loss, take-off and landing answered and confirmed, impairments for tests); its vehicle
end is served by `SimVehicle`, which publishes the `SimDrone`'s telemetry, camera frames and
range sweeps at their rates and hands the commands to the sticks, and keeps the traffic as a
.tlog of the MAVLink frames it stands for (`sim_bridge.lockstep_tlog`). Time is `LockstepTime`:
virtual seconds that stand still while anything can still run, then jump to the next thing
due, be it a sleeper's deadline (the control tick, a timeout) or the emulator's next sample.
The same seed therefore gives the same flight, many times faster than real time.

Real time (`RealtimeEmulator`, `groundstation fly` without `--link`): the emulator's own
MAVLink vehicle endpoint and MJPEG camera server on free 127.0.0.1 ports, run by the
emulator's `Runner` on the wall clock, so the ground station's real MAVLink adapter talks to
it over real UDP and HTTP.

The physics stays the emulator's: the `SimDrone` is stepped only by its `Runner`.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import math
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Self

from groundstation.link.loopback import (
    LinkRequest,
    LoopbackLink,
    LoopbackParams,
    LoopbackVehicle,
    loopback_pair,
)
from groundstation.link.tlog import TlogWriter
from groundstation.scenario import Scenario
from groundstation.types import CameraFrame, Command, FlightState, RangeReading, Telemetry
from sim_bridge.clock import LockstepClock, RealTimeClock
from sim_bridge.config import SimConfig
from sim_bridge.drone import CommandVerdict, SimDrone, VehiclePhase
from sim_bridge.lockstep_tlog import LockstepTlog
from sim_bridge.mavlink.endpoint import UdpEndpoint, open_mavlink
from sim_bridge.protocols import VideoStream
from sim_bridge.range_sensor import RangeScan
from sim_bridge.runner import TIME_EPS_S, Runner
from sim_bridge.sensors import AttitudeMeasurement, FlowMeasurement

if TYPE_CHECKING:  # aiohttp's server: imported by the real-time emulator only
    from sim_bridge.camera_server import MjpegServer

SETTLE_YIELDS = 16  # at most this many event-loop rounds let woken tasks run before time moves on
WATCHER_DRAIN_FRAMES, WATCHER_DRAIN_PERIOD_S = 10, 0.02
FLIGHT_STATE = {
    VehiclePhase.LANDED: FlightState.LANDED,
    VehiclePhase.TAKING_OFF: FlightState.TAKING_OFF,
    VehiclePhase.FLYING: FlightState.FLYING,
    VehiclePhase.LANDING: FlightState.LANDING,
}


class LockstepTime:
    """A `Clock` on virtual time that drives the emulator's `Runner`.

    `sleep_until` parks the caller until the deadline; `run()` (a task) lets the event loop
    settle, then advances the emulator to the earliest of the parked deadlines and the
    emulator's own next due time, wakes the sleepers that are due, and repeats.
    """

    def __init__(self, runner: Runner) -> None:
        self._runner = runner
        self._clock = LockstepClock()
        runner.use_lockstep(self._clock)
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._order = itertools.count()
        self.advances = 0

    def now_s(self) -> float:
        return self._clock.now_s()

    async def sleep_until(self, deadline_s: float) -> None:
        if deadline_s <= self.now_s():
            await asyncio.sleep(0)
            return
        future: asyncio.Future[None] = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (deadline_s, next(self._order), future))
        await future

    async def run(self) -> None:
        """Advance virtual time for ever (cancel to stop). If the emulator fails, every
        sleeper gets the exception, so nobody waits for a time that will never come."""
        try:
            await self._advance_for_ever()
        except BaseException as exc:
            for _, _, future in self._sleepers:
                if not future.done():
                    future.set_exception(exc if isinstance(exc, Exception)
                                         else RuntimeError("the lockstep clock stopped"))
            raise

    async def _advance_for_ever(self) -> None:
        while True:
            await _settle()
            while self._sleepers and self._sleepers[0][2].done():  # cancelled sleepers
                heapq.heappop(self._sleepers)
            next_s = min(self._sleepers[0][0] if self._sleepers else math.inf,
                         self._runner.next_due_s())
            if not math.isfinite(next_s):
                raise RuntimeError("lockstep: nothing is scheduled, time would stop for ever")
            self._clock.advance_to(max(next_s, self.now_s()))
            self.advances += 1
            now = self.now_s()
            while self._sleepers and self._sleepers[0][0] <= now + TIME_EPS_S:
                future = heapq.heappop(self._sleepers)[2]
                if not future.done():
                    future.set_result(None)


async def _settle() -> None:
    """Let every task that was woken run, and whatever they wake in turn: time moves on once
    only this task is ready, or after `SETTLE_YIELDS` rounds (a task that never parks)."""
    # CPython's loop keeps the callbacks due this round in `_ready`; another loop gets the
    # full count of rounds.
    ready = getattr(asyncio.get_running_loop(), "_ready", None)
    for _ in range(SETTLE_YIELDS):
        await asyncio.sleep(0)
        if ready is not None and not ready:
            return


class _Periodic:
    """Due at k / rate_hz (no drift from adding up periods); never when the rate is 0."""

    def __init__(self, rate_hz: float) -> None:
        self._period_s = 1.0 / rate_hz if rate_hz > 0 else math.inf
        self._k = 0

    @property
    def due_s(self) -> float:
        return self._k * self._period_s

    def take(self, t_s: float) -> bool:
        if self.due_s > t_s + TIME_EPS_S:
            return False
        self._k = math.floor(t_s / self._period_s + TIME_EPS_S) + 1
        return True


class SimVehicle:
    """The loopback pair's vehicle end, played by a `SimDrone` (a `Scheduled` for the Runner).

    Out: telemetry at the ATTITUDE rate of `[sim.mavlink]`, bottom-camera frames at the
    camera's rate (grey, rendered when first read), range sweeps at the
    OBSTACLE_DISTANCE rate, each stamped with the emulator's time. In: every command goes to
    the sticks, every item counts as the ground station's heartbeat (the vehicle's failsafes
    still run), take-off, land and emergency requests are answered like COMMAND_ACK.
    With `record`, it also keeps the traffic as a .tlog (`sim_bridge.lockstep_tlog`).
    """

    def __init__(self, sim: SimDrone, vehicle: LoopbackVehicle) -> None:
        self.sim = sim
        self.vehicle = vehicle
        rates = sim.config.mavlink
        self._telemetry = _Periodic(rates.attitude_rate_hz)
        # Not among `next_due_s`: the .tlog's heartbeats ride on the next sample, so that
        # recording never moves the lockstep's time steps (the same flight with or without).
        self._heartbeats = _Periodic(rates.heartbeat_rate_hz)
        self.tlog: LockstepTlog | None = None
        self._frames = _Periodic(sim.config.camera.frame_rate_hz if sim.camera is not None
                                 else 0.0)
        self._ranges = _Periodic(rates.obstacle_distance_rate_hz if sim.range_sensor is not None
                                 else 0.0)
        vehicle.on_command = self._on_command
        self.frames_published = 0

    def next_due_s(self) -> float:
        return min(self._telemetry.due_s, self._frames.due_s, self._ranges.due_s)

    def record(self, tlog: LockstepTlog) -> None:
        self.tlog = tlog
        self.vehicle.tlog = tlog.writer

    def pump(self, t_s: float) -> None:
        tlog = self.tlog
        if tlog is not None and self._heartbeats.take(t_s):
            tlog.heartbeats(t_s)
        if self._telemetry.take(t_s):
            attitude, flow = self.sim.measure_attitude(), self.sim.measure_flow()
            self.vehicle.publish_telemetry(self._sample(t_s, attitude, flow))
            if tlog is not None:
                tlog.telemetry(t_s, attitude, flow)
        if self._frames.take(t_s):
            frame = self.sim.capture_frame()
            if frame is not None:
                # Grey, as the detector reads it, and rendered only if the ground station
                # looks at it (a frame overwritten unread costs nothing).
                self.vehicle.publish_frame(CameraFrame(lambda: frame.image, frame.t_s, t_s,
                                                       frame.index))
                self.frames_published += 1
        if self._ranges.take(t_s):
            scan = self.sim.scan_range()
            if scan is not None:
                self.vehicle.publish_ranges(self._sweep(t_s, scan))
                if tlog is not None:
                    tlog.ranges(t_s, scan)

    async def serve_requests(self) -> None:
        """Answer take-off, land and emergency requests for ever (cancel to stop)."""
        while True:
            request = await self.vehicle.next_request()
            self.sim.note_gcs_heartbeat()
            if self.tlog is not None:
                self.tlog.request(self.sim.time_s, request)
            self._answer(request)

    def _answer(self, request: LinkRequest) -> None:
        sim = self.sim
        if request.kind == "takeoff":
            outcome = sim.arm()
            if outcome.verdict is CommandVerdict.ACCEPTED:
                outcome = sim.takeoff()
        elif request.kind == "land":
            outcome = sim.land()
        else:
            outcome = sim.disarm(force=True)
        accepted = outcome.verdict is CommandVerdict.ACCEPTED
        self.vehicle.answer(request, accepted=accepted, reason=outcome.reason)
        if self.tlog is not None:
            self.tlog.answer(sim.time_s, request, outcome.verdict)

    def _on_command(self, command: Command) -> None:
        self.sim.note_gcs_heartbeat()
        self.sim.set_stick(command)
        if self.tlog is not None:
            self.tlog.command(self.sim.time_s, command)

    def _sample(self, t_s: float, attitude: AttitudeMeasurement, flow: FlowMeasurement
                ) -> Telemetry:
        sim = self.sim
        return Telemetry(
            time_s=t_s, roll_rad=attitude.roll_rad, pitch_rad=attitude.pitch_rad,
            yaw_rad=attitude.yaw_rad, altitude_m=flow.ground_distance_m,
            vx_body_mps=flow.v_forward_mps, vy_body_mps=flow.v_left_mps,
            vz_mps=sim.state.vz_mps, battery_pct=sim.battery.remaining_pct, armed=sim.armed,
            flight_state=FLIGHT_STATE[sim.phase])

    def _sweep(self, t_s: float, scan: RangeScan) -> RangeReading:
        seen = [(b, d) for b, d in zip(scan.bearings_rad, scan.distances_m, strict=True)
                if d is not None]
        return RangeReading(
            time_s=t_s,
            bearings_rad=tuple(b for b, _ in seen),
            distances_m=tuple(d for _, d in seen),
            clear_bearings_rad=tuple(b for b, d in zip(scan.bearings_rad, scan.distances_m,
                                                       strict=True) if d is None),
            min_range_m=scan.min_range_m, max_range_m=scan.max_range_m,
            sector_width_rad=scan.sector_width_rad)


class LockstepEmulator:
    """`async with LockstepEmulator(scenario, config) as emu:` then fly `emu.link` on
    `emu.clock`; with `tlog_path`, the flight's traffic goes there as MAVLink
    (`sim_bridge.lockstep_tlog`). Leaving stops the emulator's tasks (cancel, then await)
    and closes the .tlog."""

    def __init__(self, scenario: Scenario, config: SimConfig, *, seed: int | None = None,
                 link_params: LoopbackParams | None = None, tlog_path: Path | None = None
                 ) -> None:
        self.sim = SimDrone(scenario, config, seed=seed)
        self.runner = Runner(self.sim)
        self.clock = LockstepTime(self.runner)
        self.link: LoopbackLink
        vehicle: LoopbackVehicle
        self.link, vehicle = loopback_pair(clock=self.clock, seed=self.sim.seed,
                                           params=link_params or LoopbackParams())
        self.vehicle = SimVehicle(self.sim, vehicle)
        self.runner.add(self.vehicle)
        self._tlog_path = tlog_path
        self._tasks: list[asyncio.Task[None]] = []

    def runtime_time_s(self, sim_time_s: float) -> float:
        """The ground station's clock reading at emulator time `sim_time_s` (one clock)."""
        return sim_time_s

    async def __aenter__(self) -> Self:
        if self._tlog_path is not None:
            self.vehicle.record(LockstepTlog(TlogWriter(self._tlog_path), self.sim))
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self.clock.run(), name="lockstep-clock"),
                       loop.create_task(self.vehicle.serve_requests(), name="sim-requests")]
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        try:
            await stop_tasks(self._tasks, failing=exc is not None)
        finally:
            if self.vehicle.tlog is not None:
                self.vehicle.tlog.close()


class RealtimeEmulator:
    """The emulator on real sockets, in real time: `emu.uri` is the MAVLink link to use."""

    def __init__(self, scenario: Scenario, config: SimConfig, *, seed: int | None = None,
                 host: str = "127.0.0.1") -> None:
        self.sim = SimDrone(scenario, config, seed=seed)
        self.runner = Runner(self.sim)
        self.host = host
        self.camera: MjpegServer | None = None
        self.endpoint: UdpEndpoint | None = None
        self._offset_s = 0.0
        self._stop = asyncio.Event()
        self._tasks: list[asyncio.Task[None]] = []

    @property
    def uri(self) -> str:
        """`mavlink+udp://HOST:PORT?mode=connect` of the vehicle endpoint."""
        assert self.endpoint is not None, "enter the emulator first"
        host, port = self.endpoint.address
        return f"mavlink+udp://{host}:{port}?mode=connect"

    def runtime_time_s(self, sim_time_s: float) -> float:
        """The event loop's clock reading (the ground station's) at emulator time."""
        return sim_time_s + self._offset_s

    async def __aenter__(self) -> Self:
        sim = self.sim
        video: VideoStream | None = None
        try:
            if sim.camera is not None:
                from sim_bridge.camera_server import MjpegServer

                self.camera = MjpegServer(sim)
                await self.camera.start(self.host, 0)
                self.runner.add(self.camera)
                video = VideoStream.of_camera(self.camera.stream_uri, sim.camera.model,
                                              sim.config.camera.frame_rate_hz)
            self.endpoint = await open_mavlink(sim, bind=(self.host, 0), gcs=None,
                                           now=self.runner.sync, video=video)
            self.runner.add(self.endpoint)
        except BaseException:
            await self._close()
            raise
        clock = RealTimeClock()
        loop = asyncio.get_running_loop()
        self._offset_s = loop.time() - clock.now_s()
        self._tasks = [loop.create_task(
            self.runner.run_realtime(clock, self._stop, stop_at_mission_end=False),
            name="sim-realtime")]
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self._close(failing=exc is not None)

    async def _close(self, *, failing: bool = True) -> None:
        self._stop.set()
        await stop_tasks(self._tasks, failing=failing)
        if self.endpoint is not None:
            self.endpoint.close()
        if self.camera is not None:
            await self._let_watchers_go(self.camera)
            await self.camera.close()

    @staticmethod
    async def _let_watchers_go(camera: MjpegServer) -> None:
        """A stream whose reader went away ends at its next write: offer a few more frames
        so that each one ends by itself rather than being cancelled by `close`."""
        for _ in range(WATCHER_DRAIN_FRAMES):
            if not camera.watchers:
                return
            camera.render_now()
            await asyncio.sleep(WATCHER_DRAIN_PERIOD_S)


async def stop_tasks(tasks: list[asyncio.Task[None]], *, failing: bool) -> None:
    """Cancel, then await each task. A task that had failed raises its error, unless an
    error is on its way out already (`failing`): that one is not to be replaced."""
    for task in tasks:
        task.cancel()
    for task in tasks:
        try:
            await task
        except asyncio.CancelledError:
            pass
        except Exception:
            if not failing:
                raise
    tasks.clear()

