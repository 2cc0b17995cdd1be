"""The far ends of the contract suite: one driver per `DroneLink` adapter.

A driver owns the link under test and the vehicle behind it, and speaks in the project's
values: what the vehicle received and, for a scripted vehicle, what it should report and how
it should answer. Where an adapter genuinely differs, its driver says so in its
`capabilities` (tests/link/vehicle_report.py) and the suite reads them:
- `loopback`: the in-memory pair, a scripted autopilot on its vehicle end;
- `mavlink`: `MavlinkUdpLink` against a pymavlink peer over real UDP;
- `ardrone`: `ArdroneUdpLink` against a scripted AR.Drone over real UDP/TCP;
- `emulator`: the default link of `groundstation fly` (the in-process emulator on its own
  ports, `MavlinkUdpLink` to it): a physical drone, so it reports what it does, not what it
  is told.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import typing
from collections.abc import AsyncIterator
from dataclasses import replace
from typing import Protocol

import numpy as np
import pytest
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.loopback import LinkRequest, LoopbackParams, LoopbackVehicle, loopback_pair
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import MavlinkEndpoint, MavlinkParams
from groundstation.ports import DroneLink
from groundstation.scenario import load_scenario
from groundstation.types import CameraFrame, Command, FlightState, RangeReading, Telemetry
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.inprocess_link import RealtimeEmulator
from tests.link.ardrone.peer import ArdroneDriver, ardrone_driver
from tests.link.mavlink.peer import MavlinkPeer, manual_control_as_body, ned_velocity
from tests.link.mjpeg_server import MjpegServer, jpeg
from tests.link.vehicle_report import (
    CONNECT_TIMEOUT_S,
    LINK_LOSS_S,
    Answer,
    Capabilities,
    Report,
    Request,
)
from tests.support.paths import CONFIGS
from tests.support.ports import free_udp_port

EMULATOR_SCENARIO = CONFIGS / "fig14_room.toml"


class Driver(Protocol):
    """What the suite needs of every driver, and the flags where the adapters differ."""

    capabilities: Capabilities  # `scripted`: the driver is a `ScriptedDriver`

    @property
    def link(self) -> DroneLink: ...

    def received_commands(self) -> list[tuple[float, float, float, float]]: ...


class ScriptedDriver(Driver, Protocol):
    """A vehicle that does what the test says."""

    report: Report

    def set_report(self, report: Report) -> None: ...
    def set_answer(self, request: Request, answer: Answer) -> None: ...
    def silence(self, silent: bool) -> None: ...
    def push_frame(self, image: NDArray[np.uint8]) -> None: ...
    def push_sweep(self, hits: list[tuple[float, float]], max_range_m: float) -> None: ...


# ---- loopback -------------------------------------------------------------------------


class LoopbackDriver:
    """Plays a simple autopilot on the vehicle end of a loopback pair."""

    capabilities = Capabilities()

    def __init__(self, vehicle: LoopbackVehicle, link: DroneLink) -> None:
        self.vehicle = vehicle
        self.link = link
        self.report = Report()
        self._answers: dict[str, Answer] = {}
        self._silent = False
        self._commands: list[tuple[float, float, float, float]] = []

    def set_report(self, report: Report) -> None:
        self.report = report

    def set_answer(self, request: Request, answer: Answer) -> None:
        self._answers[request] = answer

    def silence(self, silent: bool) -> None:
        self._silent = silent

    def received_commands(self) -> list[tuple[float, float, float, float]]:
        return list(self._commands)

    def push_frame(self, image: NDArray[np.uint8]) -> None:
        now = asyncio.get_running_loop().time()
        self.vehicle.publish_frame(CameraFrame(image, now, now, 0))

    def push_sweep(self, hits: list[tuple[float, float]], max_range_m: float) -> None:
        seen = {round(math.degrees(b)) % 360 for b, _ in hits}
        clear = tuple(math.remainder(math.radians(-5 * i), math.tau) for i in range(72)
                      if (-5 * i) % 360 not in seen)
        self.vehicle.publish_ranges(RangeReading(
            time_s=asyncio.get_running_loop().time(), bearings_rad=tuple(b for b, _ in hits),
            distances_m=tuple(d for _, d in hits), clear_bearings_rad=clear, min_range_m=0.1,
            max_range_m=max_range_m, sector_width_rad=math.radians(5)))

    async def run(self) -> None:
        loop = asyncio.get_running_loop()
        while True:
            if not self._silent:
                r = self.report
                self.vehicle.publish_telemetry(Telemetry(
                    loop.time(), r.roll_rad, r.pitch_rad, r.yaw_rad, r.altitude_m,
                    r.forward_mps, r.left_mps, r.up_mps, float(r.battery_pct), r.armed,
                    r.flight_state))
            await asyncio.sleep(0.02)

    async def answer_requests(self) -> None:
        while True:
            request = await self.vehicle.next_request()
            self._answer(request)

    def record_command(self, cmd: Command) -> None:
        self._commands.append((cmd.forward, cmd.left, cmd.up, cmd.yaw_ccw))

    def _answer(self, request: LinkRequest) -> None:
        answer = self._answers.get(request.kind, "accept")
        if answer == "silent" or self._silent:
            return
        if answer == "deny":
            self.vehicle.answer(request, accepted=False, reason="test says no")
            return
        states = {"takeoff": FlightState.FLYING, "land": FlightState.LANDED,
                  "emergency": FlightState.EMERGENCY}
        self.report = replace(self.report, flight_state=states[request.kind],
                              armed=request.kind == "takeoff")
        self.vehicle.answer(request, accepted=True)


@contextlib.asynccontextmanager
async def loopback_driver(*, connect: bool = True, silent: bool = False,
                          ) -> AsyncIterator[LoopbackDriver]:
    link, vehicle = loopback_pair(params=LoopbackParams(connect_timeout_s=CONNECT_TIMEOUT_S,
                                                        link_loss_s=LINK_LOSS_S))
    driver = LoopbackDriver(vehicle, link)
    vehicle.on_command = driver.record_command
    driver.silence(silent)
    async with asyncio.TaskGroup() as tasks:
        runners = [tasks.create_task(driver.run()), tasks.create_task(driver.answer_requests())]
        try:
            if connect:
                async with link:
                    yield driver
            else:
                yield driver
        finally:
            for runner in runners:
                runner.cancel()


# ---- MAVLink over UDP -----------------------------------------------------------------

_COMMANDS: dict[Request, int] = {
    "takeoff": mavlink.MAV_CMD_NAV_TAKEOFF,
    "land": mavlink.MAV_CMD_NAV_LAND,
    "emergency": mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
}
_LANDED_STATES = {
    FlightState.LANDED: mavlink.MAV_LANDED_STATE_ON_GROUND,
    FlightState.FLYING: mavlink.MAV_LANDED_STATE_IN_AIR,
    FlightState.TAKING_OFF: mavlink.MAV_LANDED_STATE_TAKEOFF,
    FlightState.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
}

TEST_MAVLINK_PARAMS = MavlinkParams(
    heartbeat_period_s=0.2, link_loss_s=LINK_LOSS_S, connect_timeout_s=CONNECT_TIMEOUT_S,
    command_ack_timeout_s=0.25, command_attempts=3, command_in_progress_s=2.0,
    video_request_period_s=0.2)
# The emulator's vehicle beats once a second: the link-loss time stays the adapter's own.
EMULATOR_MAVLINK_PARAMS = MavlinkParams(connect_timeout_s=5.0)


class MavlinkDriver:
    """Drives a `MavlinkPeer` (pymavlink frames over UDP) from project values; its camera's
    JPEGs are decoded to grey."""

    capabilities = Capabilities(grey_frames=True)

    def __init__(self, peer: MavlinkPeer, link: DroneLink, camera: MjpegServer) -> None:
        self.peer = peer
        self.link = link
        self.camera = camera
        self.report = Report()

    def set_report(self, report: Report) -> None:
        self.report = report
        s = self.peer.state
        s.roll_rad, s.pitch_rad, s.yaw_ned_rad = report.roll_rad, report.pitch_rad, -report.yaw_rad
        s.vn_mps, s.ve_mps = ned_velocity(report.forward_mps, report.left_mps, report.yaw_rad)
        s.vd_mps, s.down_m = -report.up_mps, -report.altitude_m
        s.battery_pct, s.armed = report.battery_pct, report.armed
        s.landed_state = _LANDED_STATES[report.flight_state]
        self.peer.send_status_now()
        self.peer.send(self.peer.heartbeat_message())

    def set_answer(self, request: Request, answer: Answer) -> None:
        self.peer.policies[_COMMANDS[request]] = answer

    def silence(self, silent: bool) -> None:
        self.peer.silent = silent

    def received_commands(self) -> list[tuple[float, float, float, float]]:
        return [manual_control_as_body(m) for m in self.peer.received.manual_controls]

    def push_frame(self, image: NDArray[np.uint8]) -> None:
        self.camera.push(jpeg(image))

    def push_sweep(self, hits: list[tuple[float, float]], max_range_m: float) -> None:
        max_cm = round(max_range_m * 100)
        distances = [max_cm + 1] * 72  # 72 sectors of 5 degrees, clockwise from forward
        for bearing_rad, distance_m in hits:
            distances[round(-math.degrees(bearing_rad) / 5) % 72] = round(distance_m * 100)
        self.peer.send_obstacles(distances, increment_deg=5.0, max_cm=max_cm)


@contextlib.asynccontextmanager
async def mavlink_driver(*, connect: bool = True, silent: bool = False,
                         params: MavlinkParams = TEST_MAVLINK_PARAMS,
                         ) -> AsyncIterator[MavlinkDriver]:
    port = free_udp_port()
    link = MavlinkUdpLink(MavlinkEndpoint("listen", "127.0.0.1", port), params)
    async with MjpegServer() as camera, MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer:
        peer.video_uri = camera.url
        driver = MavlinkDriver(peer, link, camera)
        driver.silence(silent)
        if connect:
            async with link:
                yield driver
        else:
            yield driver


# ---- the in-process emulator ---------------------------------------------------------


class EmulatorDriver:
    """The emulator of `groundstation fly` (no link given) behind the MAVLink adapter, as
    fly.py builds it; what the drone received is each command its firmware handed to the
    sticks."""

    # A physical drone: a climb to the mission altitude, and the way down, take a while.
    capabilities = Capabilities(scripted=False, flight_change_s=15.0)

    def __init__(self, emulator: RealtimeEmulator, link: DroneLink) -> None:
        self.emulator = emulator
        self.link = link
        self._commands: list[tuple[float, float, float, float]] = []
        sim = emulator.sim
        hand_over = sim.set_stick

        def record(command: Command) -> bool:
            self._commands.append(as_tuple(command))
            return hand_over(command)

        sim.set_stick = record  # type: ignore[method-assign]

    def received_commands(self) -> list[tuple[float, float, float, float]]:
        return list(self._commands)


@contextlib.asynccontextmanager
async def emulator_driver(*, connect: bool = True) -> AsyncIterator[EmulatorDriver]:
    scenario = load_scenario(EMULATOR_SCENARIO)
    config = sim_config_from_scenario(scenario)
    # The generic vehicle: its sticks are the link's commands as sent. ArduPilot and PX4 fly
    # velocity setpoints through their own loops (tests/link/mavlink/test_interface_*.py).
    config = replace(config, mavlink=replace(config.mavlink, autopilot="generic"))
    async with RealtimeEmulator(scenario, config) as emulator:
        link = MavlinkUdpLink.from_uri(emulator.uri, EMULATOR_MAVLINK_PARAMS)
        driver = EmulatorDriver(emulator, link)
        if connect:
            async with link:
                yield driver
        else:
            yield driver


CAPABILITIES = {"loopback": LoopbackDriver.capabilities, "mavlink": MavlinkDriver.capabilities,
                "ardrone": ArdroneDriver.capabilities, "emulator": EmulatorDriver.capabilities}
ADAPTERS = tuple(CAPABILITIES)


def open_scripted(adapter: str, *, connect: bool = True, silent: bool = False,
                  ) -> contextlib.AbstractAsyncContextManager[ScriptedDriver]:
    """`open_driver` for a test that scripts the vehicle; skipped where it is not scripted."""
    if not CAPABILITIES[adapter].scripted:
        pytest.skip(f"{adapter}: the vehicle is not scripted (it reports what it does)")
    return typing.cast(contextlib.AbstractAsyncContextManager[ScriptedDriver],
                       open_driver(adapter, connect=connect, silent=silent))


def open_driver(adapter: str, *, connect: bool = True, silent: bool = False,
                ) -> contextlib.AbstractAsyncContextManager[Driver]:
    if adapter == "loopback":
        return loopback_driver(connect=connect, silent=silent)
    if adapter == "mavlink":
        return mavlink_driver(connect=connect, silent=silent)
    if adapter == "ardrone":
        return ardrone_driver(connect=connect, silent=silent)
    assert not silent, "the emulator cannot be told to fall silent (it is not scripted)"
    return emulator_driver(connect=connect)


def as_tuple(cmd: Command) -> tuple[float, float, float, float]:
    return cmd.forward, cmd.left, cmd.up, cmd.yaw_ccw
