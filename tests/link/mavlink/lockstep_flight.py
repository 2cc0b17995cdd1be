"""A whole flight over real UDP in lockstep: the runtime and `MavlinkUdpLink` against the
emulator's MAVLink vehicle (`sim_bridge.mavlink.endpoint`, a chosen `--autopilot`
personality) and its MJPEG camera, all on one virtual clock (`LockstepTime`).

The parts are the ones `RealtimeEmulator` and `groundstation fly --link mavlink+udp://...`
put together; only the clock differs: the emulator steps when every party waits on the
clock, and the link takes the same clock for its periods and stamps (the network's own
waits, an ACK, stay real). Bounded on the wall clock.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import MavlinkEndpoint, MavlinkParams
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
from groundstation.runtime.flight_loop import FlightRuntime, TickView, tile_localizer
from groundstation.runtime.records import truth_records
from groundstation.runtime.setup import FlightSetup, load_setup
from groundstation.runtime.summary import summarize
from sim_bridge.camera_server import MjpegServer
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import SimDrone
from sim_bridge.inprocess_link import LockstepTime
from sim_bridge.mavlink.endpoint import UdpEndpoint, open_mavlink
from sim_bridge.protocols import VideoStream
from sim_bridge.runner import Runner
from tests.runtime.lockstep import DEFAULT_SCENARIO

WALL_LIMIT_S = 240.0
HOST = "127.0.0.1"


@dataclass
class UdpEmulator:
    sim: SimDrone
    clock: LockstepTime
    endpoint: UdpEndpoint

    def link(self, setup: FlightSetup, params: MavlinkParams,
             tlog_path: Path | None = None) -> MavlinkUdpLink:
        host, port = self.endpoint.address
        return MavlinkUdpLink(MavlinkEndpoint("connect", host, port), params, plant=setup.plant,
                              clock=self.clock, tlog_path=tlog_path)


@contextlib.asynccontextmanager
async def udp_emulator(setup: FlightSetup, autopilot: str, *, seed: int | None = None,
                       ) -> AsyncIterator[UdpEmulator]:
    sim = SimDrone(setup.scenario, sim_config_from_scenario(setup.scenario), seed=seed)
    runner = Runner(sim)
    clock = LockstepTime(runner)
    camera = MjpegServer(sim)
    await camera.start(HOST, 0)
    runner.add(camera)
    assert sim.camera is not None
    video = VideoStream.of_camera(camera.stream_uri, sim.camera.model,
                                  sim.config.camera.frame_rate_hz)
    endpoint = await open_mavlink(sim, bind=(HOST, 0), gcs=None, now=runner.sync, video=video,
                                  autopilot=autopilot)
    runner.add(endpoint)
    ticking = asyncio.get_running_loop().create_task(clock.run(), name="lockstep-clock")
    try:
        yield UdpEmulator(sim, clock, endpoint)
    finally:
        ticking.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await ticking
        endpoint.close()
        await camera.close()


@dataclass
class UdpFlown:
    setup: FlightSetup
    emulator: UdpEmulator
    link: MavlinkUdpLink
    records: list[dict[str, Any]]
    tlog: Path  # the link's .tlog: every frame, both directions

    @property
    def summary(self) -> dict[str, Any]:
        return summarize(self.records, log="", plot=None)

    def events(self, kind: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["kind"] == "event" and r["event"] == kind]


async def fly_udp_lockstep(tmp_path: Path, autopilot: str, scenario: Path = DEFAULT_SCENARIO,
                           *, seed: int | None = None, params: MavlinkParams | None = None,
                           on_tick: Callable[[TickView, UdpEmulator, MavlinkUdpLink], None]
                           | None = None,
                           ) -> UdpFlown:
    """One flight of `scenario` against the `autopilot` personality."""
    setup = load_setup(scenario)
    base = params or MavlinkParams()
    link_params = dataclasses.replace(
        base, connect_timeout_s=setup.runtime.connect_timeout_s,
        link_loss_s=setup.runtime.link_loss_s,
        takeoff_altitude_m=setup.scenario.mission.altitude_m)
    log_path = tmp_path / f"udp-{autopilot}-{len(list(tmp_path.glob('udp-*.jsonl')))}.jsonl"
    async with udp_emulator(setup, autopilot, seed=seed) as emulator:
        link = emulator.link(setup, link_params, log_path.with_suffix(".tlog"))
        with FlightLogWriter(log_path) as writer:
            flight = FlightRuntime(
                setup.scenario, link=link, clock=emulator.clock,
                localize=tile_localizer(setup.localizer()), params=setup.runtime,
                control=setup.control, plant=setup.plant, planner=setup.planner,
                log_writer=writer, inline_localization=True,
                on_tick=None if on_tick is None else lambda view: on_tick(view, emulator, link))
            async with asyncio.timeout(WALL_LIMIT_S):
                finished = await flight.run()
    sim = emulator.sim
    truth = truth_records(sim.trajectory(), lambda t: t - finished.start_s, sim.score(),
                          sim.time_s)
    return UdpFlown(setup, emulator, link, [*read_flight_log(log_path), *truth],
                    log_path.with_suffix(".tlog"))
