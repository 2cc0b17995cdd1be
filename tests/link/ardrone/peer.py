"""A scripted AR.Drone 2.0 for the contract suite: it reports exactly what it is told to.

No SimDrone behind it: the navdata says what `Report` (tests/link/vehicle_report.py) says,
REF is answered by a per-request policy, PCMDs are recorded, pushed images go out as H.264
in PaVE on its TCP port and pushed sweeps in the range-sweep option. The bytes are the
project's codecs, the sockets real loopback ones. `ArdroneDriver` is the contract's `Driver` for it.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import AsyncIterator
from dataclasses import replace
from typing import Any, Self

import numpy as np
from numpy.typing import NDArray

from groundstation.link.ardrone.adapter import ArdroneUdpLink
from groundstation.link.ardrone.at import Pcmd, PcmdMag, Ref, command_from_pcmd
from groundstation.link.ardrone.navdata import (
    ControlState,
    DemoData,
    DroneState,
    command_ack_after,
    encode_navdata,
)
from groundstation.link.ardrone.options import (
    drone_clock_s,
    encode_range_option,
    encode_time_option,
    with_options,
)
from groundstation.link.ardrone.params import ArdroneParams
from groundstation.link.ardrone.pave import pave_for_h264
from groundstation.link.h264 import H264Encoder, H264EncoderParams
from groundstation.types import FlightState
from sim_bridge.ardrone.at_parser import AtParser
from tests.link.vehicle_report import (
    CONNECT_TIMEOUT_S,
    LINK_LOSS_S,
    Answer,
    Capabilities,
    Report,
    Request,
)

NAVDATA_RATE_HZ = 50.0
CONTROL_STATES = {
    FlightState.LANDED: ControlState.LANDED,
    FlightState.TAKING_OFF: ControlState.TRANS_TAKEOFF,
    FlightState.FLYING: ControlState.FLYING,
    FlightState.LANDING: ControlState.TRANS_LANDING,
    FlightState.EMERGENCY: ControlState.LANDED,  # with the emergency state bit
}
SWEEP_SECTORS, SWEEP_STEP_DEG = 72, 5

TEST_PARAMS = ArdroneParams(connect_timeout_s=CONNECT_TIMEOUT_S, link_loss_s=LINK_LOSS_S,
                            video_read_timeout_s=1.0, video_reconnect_delay_s=0.2)


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Any) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: Any) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))


class ArdronePeer:
    """The drone end: three loopback ports, navdata at 50 Hz to whoever woke the stream."""

    def __init__(self) -> None:
        self.report = Report()
        self.answers: dict[Request, Answer] = {}
        self.silent = False
        self.commands: list[tuple[float, float, float, float]] = []
        self.parser = AtParser()
        self._ack = False
        self._demo_mode = False
        self._emergency = False
        self._refusing = False
        self._last_ref = Ref()
        self._subscribers: set[tuple[str, int]] = set()
        self._sweep: bytes | None = None
        self._sequence = 0
        self._video_writers: list[asyncio.StreamWriter] = []
        self._video_tasks: set[asyncio.Task[None]] = set()
        self._encoder: H264Encoder | None = None
        self._frames = 0
        self._at: asyncio.DatagramTransport | None = None
        self._navdata: asyncio.DatagramTransport | None = None
        self._server: asyncio.Server | None = None
        self._task: asyncio.Task[None] | None = None

    async def __aenter__(self) -> Self:
        loop = asyncio.get_running_loop()
        self._at, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(self._on_at), local_addr=("127.0.0.1", 0))
        self._navdata, _ = await loop.create_datagram_endpoint(
            lambda: _Datagrams(lambda data, addr: self._subscribers.add(addr)),
            local_addr=("127.0.0.1", 0))
        self._server = await asyncio.start_server(self._serve_video, "127.0.0.1", 0)
        self._task = asyncio.create_task(self._stream())
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._server is not None:
            self._server.close()
        for writer in self._video_writers:
            writer.close()
        for task in list(self._video_tasks):
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self._server is not None:
            await self._server.wait_closed()
        for transport in (self._at, self._navdata):
            if transport is not None:
                transport.close()

    def uri(self) -> str:
        assert self._at and self._navdata and self._server
        at = self._at.get_extra_info("sockname")[1]
        navdata = self._navdata.get_extra_info("sockname")[1]
        video = self._server.sockets[0].getsockname()[1]
        return f"ardrone://127.0.0.1?at_port={at}&navdata_port={navdata}&video_port={video}"

    # ---- the ground station's side ------------------------------------------------------

    def _on_at(self, data: bytes, addr: tuple[str, int]) -> None:
        for received in self.parser.feed(data):
            command = received.command
            self._ack = command_ack_after(self._ack, command)
            if isinstance(command, Pcmd | PcmdMag):
                cmd = command_from_pcmd(command)
                self.commands.append((cmd.forward, cmd.left, cmd.up, cmd.yaw_ccw))
            elif isinstance(command, Ref):
                self._on_ref(command)
            elif getattr(command, "key", "") == "general:navdata_demo":
                self._demo_mode = True

    def _on_ref(self, ref: Ref) -> None:
        """Take-off and landing on the edges of bit 9 (the firmware lands on the level: a
        scripted peer lands only when told, so that `set_report` may say it flies)."""
        takeoff_edge = ref.takeoff and not self._last_ref.takeoff
        landing_edge = self._last_ref.takeoff and not ref.takeoff
        emergency_edge = ref.emergency and not self._last_ref.emergency
        self._last_ref = ref
        flying = self.report.flight_state is FlightState.FLYING
        if emergency_edge and self.answers.get("emergency", "accept") == "accept":
            self._emergency = not self._emergency
        if takeoff_edge and not flying and self.answers.get("takeoff", "accept") == "accept":
            self.report = replace(self.report, flight_state=FlightState.FLYING, armed=True)
        elif landing_edge and flying and self.answers.get("land", "accept") == "accept":
            self.report = replace(self.report, flight_state=FlightState.LANDED, armed=False)

    # ---- what the drone sends -----------------------------------------------------------

    async def _stream(self) -> None:
        loop = asyncio.get_running_loop()
        next_s = loop.time()
        while True:
            if not self.silent and self._navdata is not None:
                packet = self._packet(loop.time())
                for addr in self._subscribers:
                    self._navdata.sendto(packet, addr)
            next_s += 1.0 / NAVDATA_RATE_HZ
            await asyncio.sleep(max(0.0, next_s - loop.time()))

    def _packet(self, now_s: float) -> bytes:
        self._sequence += 1
        r = self.report
        state = DroneState.NAVDATA_DEMO if self._demo_mode else DroneState.NAVDATA_BOOTSTRAP
        if self._ack:
            state |= DroneState.COMMAND_ACK
        if r.flight_state is FlightState.FLYING:
            state |= DroneState.FLYING
        if self._emergency or r.flight_state is FlightState.EMERGENCY:
            state |= DroneState.EMERGENCY
        if self.answers.get("takeoff") == "deny":
            state |= DroneState.LOW_BATTERY  # what makes an AR.Drone refuse a take-off
        if not self._demo_mode:
            return encode_navdata(state, self._sequence)
        demo = DemoData(
            control_state=CONTROL_STATES[r.flight_state], control_minor=0,
            battery_pct=r.battery_pct, roll_rad=r.roll_rad, pitch_rad=r.pitch_rad,
            yaw_rad=r.yaw_rad, altitude_m=r.altitude_m, vx_body_mps=r.forward_mps,
            vy_body_mps=r.left_mps, vz_mps=r.up_mps)
        extras = [encode_time_option(drone_clock_s(now_s))]
        if self._sweep is not None:
            extras.append(self._sweep)
            self._sweep = None
        return with_options(encode_navdata(state, self._sequence, demo=demo), *extras)

    def push_sweep(self, hits: list[tuple[float, float]], max_range_m: float) -> None:
        """One sweep of 72 sectors of 5 degrees; `hits` are (bearing, distance) pairs."""
        bearings = [math.remainder(math.radians(-SWEEP_STEP_DEG * i), math.tau)
                    for i in range(SWEEP_SECTORS)]
        distances: list[float | None] = [None] * SWEEP_SECTORS
        for bearing, distance in hits:
            i = round(-math.degrees(bearing) / SWEEP_STEP_DEG) % SWEEP_SECTORS
            distances[i] = distance
        self._sweep = encode_range_option(bearings, distances,
                                          sector_width_rad=math.radians(SWEEP_STEP_DEG),
                                          min_range_m=0.1, max_range_m=max_range_m)

    def push_frame(self, image: NDArray[np.uint8]) -> None:
        """`image` as one IDR frame (each pushed frame decodes on its own)."""
        h, w = image.shape[:2]
        if self._encoder is None:
            self._encoder = H264Encoder(H264EncoderParams(width_px=w, height_px=h,
                                                          keyframe_interval_frames=1))
        unit = self._encoder.encode(image)
        stamp_ms = round(drone_clock_s(asyncio.get_running_loop().time()) * 1000)
        data = pave_for_h264(unit, frame_number=self._frames, timestamp_ms=stamp_ms, width=w,
                             height=h)
        self._frames += 1
        for writer in self._video_writers:
            writer.write(data)

    async def _serve_video(self, reader: asyncio.StreamReader,
                           writer: asyncio.StreamWriter) -> None:
        task = asyncio.current_task()
        assert task is not None
        self._video_tasks.add(task)
        self._video_writers.append(writer)
        try:
            with contextlib.suppress(ConnectionError):
                while await reader.read(4096):
                    pass
        finally:
            self._video_writers.remove(writer)
            self._video_tasks.discard(task)
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()


class ArdroneDriver:
    """The contract's `Driver` for `ArdroneUdpLink` in front of an `ArdronePeer`.

    Where the AR.Drone differs by design: the keep-alive repeats the latest command at 30 Hz
    (the drone needs one at least every 2 s), so the drone sees each command many times; its
    images are grey (the H.264 decoder's output); a refused take-off is a state bit
    (VBAT_LOW), not an answer; the emergency shows in navdata's state.
    """

    capabilities = Capabilities(sees_each_command=False, refusal_says="refused by the drone",
                                grey_frames=True, reports_emergency=True)

    def __init__(self, peer: ArdronePeer, link: ArdroneUdpLink) -> None:
        self.peer = peer
        self.link = link

    @property
    def report(self) -> Report:
        return self.peer.report

    def set_report(self, report: Report) -> None:
        self.peer.report = report

    def set_answer(self, request: Request, answer: Answer) -> None:
        self.peer.answers[request] = answer

    def silence(self, silent: bool) -> None:
        self.peer.silent = silent

    def received_commands(self) -> list[tuple[float, float, float, float]]:
        return list(self.peer.commands)

    def push_frame(self, image: NDArray[np.uint8]) -> None:
        self.peer.push_frame(image)

    def push_sweep(self, hits: list[tuple[float, float]], max_range_m: float) -> None:
        self.peer.push_sweep(hits, max_range_m)


@contextlib.asynccontextmanager
async def ardrone_driver(*, connect: bool = True, silent: bool = False,
                         ) -> AsyncIterator[ArdroneDriver]:
    async with ArdronePeer() as peer:
        peer.silent = silent
        link = ArdroneUdpLink.from_uri(peer.uri(), TEST_PARAMS)
        driver = ArdroneDriver(peer, link)
        if connect:
            async with link:
                yield driver
        else:
            yield driver
