"""The far ends of the contract suite: one driver per `DroneLink` adapter.

A driver owns the link under test and the vehicle behind it, and speaks in the project's
values: what the vehicle should report, how it should answer, what it received.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
from collections.abc import AsyncIterator
from dataclasses import dataclass, replace
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.loopback import LinkRequest, LoopbackParams, LoopbackVehicle, loopback_pair
from groundstation.link.mavlink.adapter import MavlinkEndpoint, MavlinkParams, MavlinkUdpLink
from groundstation.ports import DroneLink
from groundstation.types import CameraFrame, Command, FlightState, RangeReading, Telemetry
from tests.link.mavlink.peer import MavlinkPeer, manual_control_as_body, ned_velocity
from tests.link.mjpeg_server import MjpegServer, jpeg

Answer = Literal["accept", "deny", "silent"]
Request = Literal["takeoff", "land", "emergency"]
ADAPTERS = ("loopback", "mavlink")

CONNECT_TIMEOUT_S = 1.5
LINK_LOSS_S = 0.8


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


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


class Driver(Protocol):
    link: DroneLink
    report: Report

    def set_report(self, report: Report) -> None: ...
    def set_answer(self, request: Request, answer: Answer) -> None: ...
    def silence(self, silent: bool) -> None: ...
    def received_commands(self) -> list[tuple[float, float, float, float]]: ...
    def push_frame(self, image: NDArray[np.uint8]) -> None: ...
    def push_sweep(self, hits: list[tuple[float, float]], max_range_m: float) -> None: ...


# ---- loopback -------------------------------------------------------------------------


class LoopbackDriver:
    """Plays a simple autopilot on the vehicle end of a loopback pair."""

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


class MavlinkDriver:
    """Drives a `MavlinkPeer` (pymavlink frames over UDP) from project values."""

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


def open_driver(adapter: str, *, connect: bool = True, silent: bool = False,
                ) -> contextlib.AbstractAsyncContextManager[Driver]:
    if adapter == "loopback":
        return loopback_driver(connect=connect, silent=silent)
    return mavlink_driver(connect=connect, silent=silent)


def as_tuple(cmd: Command) -> tuple[float, float, float, float]:
    return cmd.forward, cmd.left, cmd.up, cmd.yaw_ccw
