"""The bottom camera over the AR.Drone's TCP video: decoded frames, their times, reconnects."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from pathlib import Path

import numpy as np
import pytest

from groundstation.link.ardrone.adapter import ArdroneUdpLink
from groundstation.localization.localizer import Localizer
from groundstation.types import CameraFrame, Command, Telemetry, wrap_angle_rad
from sim_bridge.config import floor_and_camera
from tests.link.ardrone.proxies import TcpProxy
from tests.sim_bridge.ardrone_emulator import TEST_LINK, running_emulator, scenario_file

pytestmark = pytest.mark.realtime


async def next_frame(frames: AsyncIterator[CameraFrame], timeout_s: float = 3.0) -> CameraFrame:
    async with asyncio.timeout(timeout_s):
        return await anext(frames)


async def test_frames_decode_and_the_localizer_finds_the_true_pose_in_them() -> None:
    async with running_emulator() as emulator:
        sim = emulator.sim
        async with ArdroneUdpLink.from_uri(emulator.uri(), TEST_LINK) as link:
            await link.takeoff(timeout=10.0)
            floor, camera = floor_and_camera(sim.scenario)
            localizer = Localizer(floor, camera)
            frames, latest = link.frames(), await Follower.start(link.telemetry())
            errors_m: list[float] = []
            for _ in range(6):  # moving, so that a wrong capture time shows as a wrong pose
                link.send_command(Command(forward=0.05, yaw_ccw=0.1))
                frame = await next_frame(frames)
                image = frame.image
                assert image is not None and image.dtype == np.uint8
                assert image.shape == (camera.height_px, camera.width_px)  # grey
                assert frame.capture_time_s <= frame.receive_time_s < frame.capture_time_s + 0.1
                now = latest.sample
                fix = localizer.locate(frame.image, altitude_m=now.altitude_m,
                                       roll_rad=now.roll_rad, pitch_rad=now.pitch_rad)
                assert fix is not None
                # The capture time, mapped through the navdata time option, names the
                # physics step the frame was rendered at (or the next one).
                truth = min(emulator.truth.around(emulator.sim_time_s(frame.capture_time_s),
                                                  0.006),
                            key=lambda r: np.hypot(r.x_m - fix.x_m, r.y_m - fix.y_m))
                errors_m.append(float(np.hypot(truth.x_m - fix.x_m, truth.y_m - fix.y_m)))
                assert abs(wrap_angle_rad(truth.yaw_rad - fix.yaw_rad)) < 0.02
                await asyncio.sleep(0.1)
            latest.task.cancel()
            assert max(errors_m) < 0.02
            assert link.counters["img_no_timestamp"] == 0
            assert link.counters["h264_decode_failures"] == 0


class Follower:
    """Keeps the newest telemetry sample at hand, as the runtime's estimator does."""

    def __init__(self, first: Telemetry, stream: AsyncIterator[Telemetry]) -> None:
        self.sample = first
        self.task = asyncio.create_task(self._follow(stream))

    @classmethod
    async def start(cls, stream: AsyncIterator[Telemetry]) -> Follower:
        return cls(await anext(stream), stream)

    async def _follow(self, stream: AsyncIterator[Telemetry]) -> None:
        async for sample in stream:
            self.sample = sample


async def test_the_video_reconnects_after_the_stream_is_cut() -> None:
    async with (
        running_emulator() as emulator,
        TcpProxy(("127.0.0.1", emulator.ports[2])) as proxy,
    ):
        uri = emulator.uri(video_port=proxy.port)
        async with ArdroneUdpLink.from_uri(uri, TEST_LINK) as link:
            frames = link.frames()
            before = await next_frame(frames)
            proxy.cut()
            async with asyncio.timeout(3.0):
                while link.counters["video_connects"] < 2:
                    await asyncio.sleep(0.02)
            cut_at = asyncio.get_running_loop().time()
            after = await next_frame(frames)
            while after.receive_time_s < cut_at:
                after = await next_frame(frames)
            assert after.sequence > before.sequence
            counters = link.counters
            assert counters["video_disconnects"] >= 1 and proxy.connections >= 2
            assert counters["h264_decode_failures"] == 0  # the new client starts at an IDR
            assert emulator.endpoint.counters()["video_clients"] >= 2


async def test_the_front_camera_is_not_simulated_so_channel_0_streams_nothing(
        tmp_path: Path) -> None:
    async with (
        running_emulator(scenario_file(tmp_path)) as emulator,
        ArdroneUdpLink.from_uri(emulator.uri(video_channel=0), TEST_LINK) as link,
    ):
        await asyncio.sleep(1.0)
        assert link.counters["video_connects"] == 1
        assert link.counters["frames_published"] == 0
        assert emulator.endpoint.counters()["video_frames_encoded"] == 0
