"""The `DroneLink` contract, run against every adapter (tests/link/drivers.py: the loopback
pair, MAVLink over real UDP, the AR.Drone over real UDP/TCP, the in-process emulator).

Where an adapter differs by design, its driver's `capabilities` say how, and the test
reads them: a vehicle that holds the latest command is sampled (`sees_each_command`), a grey
camera's frames are compared in grey (`grey_frames`), a refusal reads as the adapter words it
(`refusal_says`). A test that scripts the vehicle (its report, answers, silence, frames,
sweeps) opens it with `open_scripted`, and is skipped where the vehicle is not scripted.
"""

from __future__ import annotations

import asyncio
import itertools
import math
import time
import typing
from collections.abc import AsyncIterator

import cv2
import numpy as np
import pytest

from groundstation.errors import CommandDeniedError, LinkTimeoutError
from groundstation.types import Command, FlightState, Telemetry
from tests.link.drivers import ADAPTERS, ScriptedDriver, open_driver, open_scripted
from tests.link.mjpeg_server import sample_image
from tests.link.vehicle_report import CONNECT_TIMEOUT_S, LINK_LOSS_S, Report

pytestmark = pytest.mark.parametrize("adapter", ADAPTERS)


async def first(stream: AsyncIterator[Telemetry], predicate: object, timeout_s: float = 2.0,
                ) -> Telemetry:
    async with asyncio.timeout(timeout_s):
        async for sample in stream:
            if callable(predicate) and predicate(sample):
                return sample
    raise AssertionError("stream ended")


async def eventually(condition: object, timeout_s: float = 2.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not (callable(condition) and condition()):
            await asyncio.sleep(0.01)


def distinct(commands: list[tuple[float, float, float, float]]) -> list[tuple[float, ...]]:
    """Commands as the vehicle saw them change (a held command is seen many times)."""
    return [key for key, _ in itertools.groupby(tuple(round(v, 6) for v in c) for c in commands)]


REPORT = Report(roll_rad=0.1, pitch_rad=-0.05, yaw_rad=0.7, altitude_m=1.2, forward_mps=0.3,
                left_mps=-0.2, up_mps=0.1, battery_pct=77, armed=True,
                flight_state=FlightState.FLYING)


async def test_telemetry_arrives_in_the_project_frames(adapter: str) -> None:
    async with open_scripted(adapter) as driver:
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


async def test_a_slow_reader_gets_the_latest_sample_and_the_skips_are_counted(
        adapter: str) -> None:
    async with open_scripted(adapter) as driver:
        stream = driver.link.telemetry()
        await first(stream, lambda t: True)
        driver.set_report(Report(battery_pct=42))
        await asyncio.sleep(0.3)  # the vehicle keeps streaming meanwhile
        newest = await first(stream, lambda t: True)
        assert newest.battery_pct == 42
        assert driver.link.counters["telemetry_overwritten"] > 3


async def test_commands_reach_the_vehicle_with_their_signs(adapter: str) -> None:
    async with open_driver(adapter) as driver:
        driver.link.send_command(Command(forward=0.5, left=0.25, up=-0.4, yaw_ccw=0.1))
        sent = (0.5, 0.25, -0.4, 0.1)
        await eventually(lambda: any(c == pytest.approx(sent) for c in driver.received_commands()))
        await asyncio.sleep(0.1)  # a held command goes on being seen
        assert driver.received_commands()[-1] == pytest.approx(sent)


async def test_a_non_finite_command_is_sent_as_hover_and_counted(adapter: str) -> None:
    async with open_driver(adapter) as driver:
        if not driver.capabilities.sees_each_command:
            await eventually(lambda: bool(driver.received_commands()))
        before = len(driver.received_commands())
        driver.link.send_command(Command(forward=math.nan, left=0.3))
        driver.link.send_command(Command(up=math.inf))
        driver.link.send_command(Command(forward=3.0, yaw_ccw=-2.0))
        if driver.capabilities.sees_each_command:
            await eventually(lambda: len(driver.received_commands()) == 3)
            assert driver.received_commands() == [(0, 0, 0, 0), (0, 0, 0, 0), (1.0, 0, 0, -1.0)]
        else:
            await eventually(lambda: len(driver.received_commands()) > before + 3)
            seen = distinct(driver.received_commands()[before:])
            assert seen[-1] == (1.0, 0.0, 0.0, -1.0)
            assert set(seen[:-1]) == {(0.0, 0.0, 0.0, 0.0)}
        assert driver.link.counters["tx_nan_zeroed"] == 2
        assert driver.link.counters["tx_clamped"] == 1


@pytest.mark.realtime
async def test_takeoff_returns_once_flying_and_land_once_landed(adapter: str) -> None:
    async with open_driver(adapter) as driver:
        await driver.link.takeoff(timeout=driver.capabilities.flight_change_s)
        sample = await first(driver.link.telemetry(), lambda t: True)
        assert sample.flight_state is FlightState.FLYING
        await driver.link.land(timeout=driver.capabilities.flight_change_s)
        sample = await first(driver.link.telemetry(), lambda t: True)
        assert sample.flight_state is FlightState.LANDED


async def test_a_refused_takeoff_raises_command_denied(adapter: str) -> None:
    async with open_scripted(adapter) as driver:
        driver.set_answer("takeoff", "deny")
        await asyncio.sleep(0.1)  # a refusal that is a state bit reaches the ground station
        with pytest.raises(CommandDeniedError, match=driver.capabilities.refusal_says):
            await driver.link.takeoff(timeout=3.0)


@pytest.mark.realtime  # waits out real timeouts
async def test_an_unanswered_takeoff_times_out_within_its_timeout(adapter: str) -> None:
    async with open_scripted(adapter) as driver:
        driver.set_answer("takeoff", "silent")
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError):
            await driver.link.takeoff(timeout=1.0)
        assert time.monotonic() - start < 1.5


@pytest.mark.realtime  # the emulator takes off first, in real time
async def test_emergency_is_confirmed(adapter: str) -> None:
    async with open_driver(adapter) as driver:
        telemetry = driver.link.telemetry()
        if driver.capabilities.scripted:
            typing.cast(ScriptedDriver, driver).set_report(REPORT)  # flying, motors on
        else:  # a physical vehicle gets its motors on by taking off
            await driver.link.takeoff(timeout=driver.capabilities.flight_change_s)
        await first(telemetry, lambda t: t.armed)
        await driver.link.emergency(timeout=2.0)
        sample = await first(telemetry, lambda t: not t.armed)  # the vehicle says so
        if driver.capabilities.reports_emergency:
            assert sample.flight_state is FlightState.EMERGENCY


@pytest.mark.realtime  # waits out real timeouts
async def test_a_silent_vehicle_times_out_the_connect_without_hanging(adapter: str) -> None:
    async with open_scripted(adapter, connect=False, silent=True) as driver:
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError, match="within"):
            await driver.link.__aenter__()
        assert time.monotonic() - start < CONNECT_TIMEOUT_S + 0.5


async def test_link_loss_is_detected_and_recovery_seen(adapter: str) -> None:
    async with open_scripted(adapter) as driver:
        assert driver.link.connected
        driver.silence(True)
        start = time.monotonic()
        await eventually(lambda: not driver.link.connected, timeout_s=LINK_LOSS_S + 1.0)
        assert time.monotonic() - start >= LINK_LOSS_S - 0.3
        driver.silence(False)
        driver.set_report(Report())
        await eventually(lambda: driver.link.connected)


async def test_camera_frames_arrive_decoded(adapter: str) -> None:
    async with open_scripted(adapter) as driver:
        image = sample_image(seed=3)
        frames = driver.link.frames()

        async def next_frame() -> np.ndarray | None:
            async for frame in frames:
                # Read in a thread, as the localization worker reads it.
                return await asyncio.to_thread(getattr, frame, "image")
            raise AssertionError("stream ended")

        got = asyncio.ensure_future(next_frame())
        async with asyncio.timeout(5.0):
            while not got.done():
                driver.push_frame(image)
                await asyncio.sleep(0.05)
        decoded = got.result()
        assert decoded is not None and decoded.dtype == np.uint8
        if driver.capabilities.grey_frames:
            grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
            assert decoded.shape == grey.shape
            assert np.abs(decoded.astype(int) - grey.astype(int)).mean() < 3.0
        else:
            assert decoded.shape == image.shape
            assert np.abs(decoded.astype(int) - image.astype(int)).mean() < 3.0


async def test_range_sweeps_arrive_body_relative(adapter: str) -> None:
    async with open_scripted(adapter) as driver:
        ranges = driver.link.ranges()
        # 1.5 m dead ahead, 0.8 m at 45 degrees to the left, 2 m on the right.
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


async def test_streams_end_when_the_link_closes(adapter: str) -> None:
    async with open_driver(adapter) as driver:
        stream = driver.link.telemetry()
        await first(stream, lambda t: True)
    async with asyncio.timeout(1.0):
        rest = [sample async for sample in stream]
    assert len(rest) <= 1
