"""The bottom camera: effects on rendered frames, and MJPEG over HTTP in lockstep."""

from __future__ import annotations

import asyncio
import itertools
import math

import cv2
import numpy as np
import pytest

from groundstation.config import build
from groundstation.errors import ConfigError
from groundstation.localization.localizer import Localizer
from groundstation.types import Pose
from sim_bridge.camera import BottomCamera
from sim_bridge.camera_server import MjpegServer
from sim_bridge.clock import LockstepClock
from sim_bridge.config import CameraParams
from sim_bridge.runner import Runner
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import make_drone

POSE = Pose(1.13, 0.87, 1.2, 0.0, 0.0, 0.4)


def _camera(**tables: dict[str, object]) -> BottomCamera:
    params = build(CameraParams, tables, source="test", where="sim.camera")
    return BottomCamera(params, np.random.default_rng(1))


def _frame(camera: BottomCamera, t_s: float = 0.0) -> np.ndarray:
    frame = camera.capture(t_s, POSE)
    assert frame is not None
    return frame.image


def test_each_effect_does_what_it_says() -> None:
    clean = _frame(_camera()).astype(np.float64)
    assert clean.shape == (240, 320)
    noisy = _frame(_camera(noise={"enabled": True, "std_grey": 6.0})).astype(np.float64)
    residual = (noisy - clean)[(clean > 30) & (clean < 220)]  # away from clipping
    assert np.std(residual) == pytest.approx(6.0, rel=0.1)
    blurred = _frame(_camera(blur={"enabled": True, "sigma_px": 2.0})).astype(np.float64)
    assert np.abs(np.diff(blurred, axis=1)).mean() < 0.7 * np.abs(np.diff(clean, axis=1)).mean()
    exposure = _camera(exposure={"enabled": True, "amplitude": 0.2, "period_s": 4.0})
    bright = _frame(exposure, t_s=1.0).astype(np.float64)  # gain 1.2 at a quarter period
    dark = _frame(exposure, t_s=3.0).astype(np.float64)  # gain 0.8
    mid = (clean > 20) & (clean < 200)
    assert np.median(bright[mid] / clean[mid]) == pytest.approx(1.2, abs=0.01)
    assert np.median(dark[mid] / clean[mid]) == pytest.approx(0.8, abs=0.01)


def test_dropped_frames_follow_their_rate() -> None:
    camera = _camera(drops={"enabled": True, "rate": 0.3})
    frames = [camera.capture(k / 30, POSE) for k in range(300)]
    assert camera.dropped == sum(f is None for f in frames)
    assert camera.dropped / 300 == pytest.approx(0.3, abs=0.07)
    assert camera.captured + camera.dropped == 300
    indices = [f.index for f in frames if f is not None]
    assert indices == sorted(indices) and len(set(indices)) == len(indices)


async def _read_part(reader: asyncio.StreamReader) -> tuple[dict[str, str], bytes]:
    async with asyncio.timeout(5):
        line = await reader.readline()
        while line.strip() != b"--frame":
            line = await reader.readline()
        headers: dict[str, str] = {}
        while (line := await reader.readline()).strip():
            key, _, value = line.decode("ascii").partition(":")
            headers[key.strip().lower()] = value.strip()
        body = await reader.readexactly(int(headers["content-length"]))
    return headers, body


async def test_frames_over_http_decode_and_localize_the_true_pose(
    write_scenario: ScenarioWriter,
) -> None:
    sim = make_drone(write_scenario("[sim]\nstart_yaw_rad = 0.4\n"), camera=True)
    runner = Runner(sim)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    server = MjpegServer(sim)
    await server.start("127.0.0.1", 0)
    runner.add(server)
    sim.arm()
    sim.takeoff()
    clock.advance_to(5.0)  # hovering, at rest
    reader, writer = await asyncio.open_connection(*server.address)
    try:
        # HTTP/1.0: the stream as it is (an HTTP/1.1 client gets it chunked)
        writer.write(b"GET /stream.mjpg HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")
        await writer.drain()
        async with asyncio.timeout(5):
            status = await reader.readline()
            while server.watchers == 0:
                await asyncio.sleep(0.01)
        assert status.startswith(b"HTTP/1.0 200")
        assert sim.camera is not None
        localizer = Localizer(sim.camera.floor, sim.camera.model)
        stamps = []
        for _ in range(6):
            clock.advance(1 / 30)
            headers, jpeg = await _read_part(reader)
            assert headers["content-type"] == "image/jpeg"
            stamps.append(float(headers["x-timestamp"]))
            image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
            assert image is not None and image.shape == (240, 320)
            truth = sim.pose
            fix = localizer.locate(
                image, altitude_m=truth.z_m, roll_rad=truth.roll_rad, pitch_rad=truth.pitch_rad
            )
            assert fix is not None
            assert math.hypot(fix.x_m - truth.x_m, fix.y_m - truth.y_m) < 0.02
            assert abs(math.remainder(fix.yaw_rad - truth.yaw_rad, math.tau)) < math.radians(1)
        assert all(b > a for a, b in itertools.pairwise(stamps))
        assert stamps[-1] == pytest.approx(sim.time_s, abs=1e-6)  # the vehicle clock
    finally:
        writer.close()
        await server.close()


async def test_unknown_paths_and_bad_requests_are_answered(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario(), camera=True)
    server = MjpegServer(sim)
    await server.start("127.0.0.1", 0)
    try:
        for request, expected in (
            (b"GET /nothing HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", b"HTTP/1.1 404"),
            (b"POST /stream.mjpg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n", b"HTTP/1.1 400"),
            (b"\xff\xfe garbage\r\n\r\n", b"HTTP/1.0 400"),  # aiohttp's parser answers
        ):
            reader, writer = await asyncio.open_connection(*server.address)
            writer.write(request)
            await writer.drain()
            async with asyncio.timeout(5):
                assert (await reader.readline()).startswith(expected)
            writer.close()
        assert server.bad_requests == 1  # the POST
    finally:
        await server.close()


def test_the_scenario_floor_and_camera_are_rendered(write_scenario: ScenarioWriter) -> None:
    path = write_scenario(
        "[localization.pattern]\nspacing_m = 0.4\n[localization.camera]\nfx_px = 300.0\n"
        "fy_px = 300.0\n"
    )
    sim = make_drone(path, camera=True)
    assert sim.camera is not None
    assert sim.camera.floor.spacing_m == 0.4 and sim.camera.model.fx_px == 300.0


def test_a_bad_localization_table_is_a_config_error(write_scenario: ScenarioWriter) -> None:
    path = write_scenario("[localization.pattern]\nspacing_m = -1.0\n")
    with pytest.raises(ConfigError, match=r"\[localization.pattern\] spacing_m"):
        make_drone(path, camera=True)
