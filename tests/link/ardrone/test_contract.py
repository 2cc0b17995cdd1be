"""The `DroneLink` contract (tests/link/test_contract.py) for the AR.Drone adapter.

tests/link/test_contract.py is parametrised over the adapters that tests/link/drivers.py
knows, so this suite runs the same contract here, with the same `Report` and helpers,
against a scripted AR.Drone (`ArdronePeer`) over real loopback sockets. Where the AR.Drone
differs by design it says so: the keep-alive repeats the latest command at 30 Hz (the drone
needs one at least every 2 s), so the drone sees each command many times; its images are
grey (the H.264 decoder's output, as BGR); a refused take-off is a state bit (VBAT_LOW),
not an answer.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import time

import cv2
import numpy as np
import pytest

from groundstation.errors import CommandDeniedError, LinkTimeoutError
from groundstation.types import Command, FlightState
from tests.link.ardrone.peer import ardrone_driver
from tests.link.drivers import CONNECT_TIMEOUT_S, LINK_LOSS_S, Report
from tests.link.mjpeg_server import sample_image
from tests.link.test_contract import REPORT, eventually, first


def distinct(commands: list[tuple[float, float, float, float]]) -> list[tuple[float, ...]]:
    """Commands as the drone saw them change (the keep-alive repeats each)."""
    return [key for key, _ in itertools.groupby(tuple(round(v, 6) for v in c) for c in commands)]


async def test_telemetry_arrives_in_the_project_frames() -> None:
    async with ardrone_driver() as driver:
        driver.set_report(REPORT)
        sample = await first(driver.link.telemetry(), lambda t: t.battery_pct == 77
                             and t.flight_state is FlightState.FLYING and t.armed
                             and abs(t.yaw_rad - 0.7) < 1e-6 and t.altitude_m > 1)
        assert sample.roll_rad == pytest.approx(0.1, abs=1e-6)
        assert sample.pitch_rad == pytest.approx(-0.05, abs=1e-6)
        assert sample.altitude_m == pytest.approx(1.2, abs=1e-6)
        assert sample.vx_body_mps == pytest.approx(0.3, abs=1e-6)
        assert sample.vy_body_mps == pytest.approx(-0.2, abs=1e-6)
        assert sample.vz_mps == pytest.approx(0.1, abs=1e-6)
        assert sample.time_s <= asyncio.get_running_loop().time()


async def test_a_slow_reader_gets_the_latest_sample_and_the_skips_are_counted() -> None:
    async with ardrone_driver() as driver:
        stream = driver.link.telemetry()
        await first(stream, lambda t: True)
        driver.set_report(Report(battery_pct=42))
        await asyncio.sleep(0.3)
        newest = await first(stream, lambda t: True)
        assert newest.battery_pct == 42
        assert driver.link.counters["telemetry_overwritten"] > 3


async def test_commands_reach_the_vehicle_with_their_signs() -> None:
    async with ardrone_driver() as driver:
        driver.link.send_command(Command(forward=0.5, left=0.25, up=-0.4, yaw_ccw=0.1))
        sent = (0.5, 0.25, -0.4, 0.1)
        await eventually(lambda: any(c == pytest.approx(sent) for c in driver.received_commands()))
        await asyncio.sleep(0.1)  # the keep-alive goes on repeating it
        assert driver.received_commands()[-1] == pytest.approx(sent)


async def test_a_non_finite_command_is_sent_as_hover_and_counted() -> None:
    async with ardrone_driver() as driver:
        await eventually(lambda: bool(driver.received_commands()))
        before = len(driver.received_commands())
        driver.link.send_command(Command(forward=math.nan, left=0.3))
        driver.link.send_command(Command(up=math.inf))
        driver.link.send_command(Command(forward=3.0, yaw_ccw=-2.0))
        await eventually(lambda: len(driver.received_commands()) > before + 3)
        seen = distinct(driver.received_commands()[before:])
        assert seen[-1] == (1.0, 0.0, 0.0, -1.0)
        assert set(seen[:-1]) == {(0.0, 0.0, 0.0, 0.0)}
        assert driver.link.counters["tx_nan_zeroed"] == 2
        assert driver.link.counters["tx_clamped"] == 1


async def test_takeoff_returns_once_flying_and_land_once_landed() -> None:
    async with ardrone_driver() as driver:
        await driver.link.takeoff(timeout=3.0)
        sample = await first(driver.link.telemetry(), lambda t: True)
        assert sample.flight_state is FlightState.FLYING
        await driver.link.land(timeout=3.0)
        sample = await first(driver.link.telemetry(), lambda t: True)
        assert sample.flight_state is FlightState.LANDED


async def test_a_refused_takeoff_raises_command_denied() -> None:
    async with ardrone_driver() as driver:
        driver.set_answer("takeoff", "deny")
        await asyncio.sleep(0.1)  # the state bit reaches the ground station
        with pytest.raises(CommandDeniedError, match="refused by the drone"):
            await driver.link.takeoff(timeout=3.0)


async def test_an_unanswered_takeoff_times_out_within_its_timeout() -> None:
    async with ardrone_driver() as driver:
        driver.set_answer("takeoff", "silent")
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError):
            await driver.link.takeoff(timeout=1.0)
        assert time.monotonic() - start < 1.5


async def test_emergency_is_confirmed() -> None:
    async with ardrone_driver() as driver:
        await driver.link.emergency(timeout=2.0)
        sample = await first(driver.link.telemetry(), lambda t: True)
        assert sample.flight_state is FlightState.EMERGENCY


async def test_a_silent_vehicle_times_out_the_connect_without_hanging() -> None:
    async with ardrone_driver(connect=False, silent=True) as driver:
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError, match="within"):
            await driver.link.__aenter__()
        assert time.monotonic() - start < CONNECT_TIMEOUT_S + 0.5


async def test_link_loss_is_detected_and_recovery_seen() -> None:
    async with ardrone_driver() as driver:
        assert driver.link.connected
        driver.silence(True)
        start = time.monotonic()
        await eventually(lambda: not driver.link.connected, timeout_s=LINK_LOSS_S + 1.0)
        assert time.monotonic() - start >= LINK_LOSS_S - 0.3
        driver.silence(False)
        driver.set_report(Report())
        await eventually(lambda: driver.link.connected)


async def test_camera_frames_arrive_decoded() -> None:
    async with ardrone_driver() as driver:
        image = sample_image(seed=3)
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        frames = driver.link.frames()

        async def next_frame() -> np.ndarray:
            async for frame in frames:
                return frame.image
            raise AssertionError("stream ended")

        got = asyncio.ensure_future(next_frame())
        async with asyncio.timeout(5.0):
            while not got.done():
                driver.push_frame(image)
                await asyncio.sleep(0.05)
        decoded = got.result()
        assert decoded.shape == image.shape and decoded.dtype == np.uint8
        assert np.abs(decoded[:, :, 0].astype(int) - grey.astype(int)).mean() < 3.0


async def test_range_sweeps_arrive_body_relative() -> None:
    async with ardrone_driver() as driver:
        ranges = driver.link.ranges()
        hits = [(0.0, 1.5), (math.radians(45), 0.8), (math.radians(-90), 2.0)]
        await asyncio.sleep(0.1)
        driver.push_sweep(hits, max_range_m=4.0)
        async with asyncio.timeout(2.0):
            sweep = await anext(aiter(ranges))
        got = sorted(zip(sweep.bearings_rad, sweep.distances_m, strict=True))
        flat = [v for pair in got for v in pair]
        assert flat == pytest.approx([v for pair in sorted(hits) for v in pair], abs=1e-6)
        assert sweep.max_range_m == pytest.approx(4.0)
        assert len(sweep.clear_bearings_rad) == 72 - 3


async def test_streams_end_when_the_link_closes() -> None:
    async with ardrone_driver() as driver:
        stream = driver.link.telemetry()
        await first(stream, lambda t: True)
    async with asyncio.timeout(1.0):
        rest = [sample async for sample in stream]
    assert len(rest) <= 1
