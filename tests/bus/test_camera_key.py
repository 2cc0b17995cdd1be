"""The camera key: a lockstep flight (the real runtime, the in-process emulator's rendered
frames) publishes `groundstation/drone1/camera` on the ground station's real zenoh bus; a
second session on loopback receives JPEGs that OpenCV decodes, at about
`camera_rate_hz` x the flight's duration, with the tiles in each frame for the overlay."""

from __future__ import annotations

import asyncio
import base64
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundstation.bus import schema
from groundstation.bus.settings import BusParams
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.errors import InputError
from groundstation.localization.settings import LocalizationConfig
from groundstation.runtime.camera_feed import camera_feed
from tests.bus.zenoh_fixtures import Collector, bus_params, other_session
from tests.runtime.lockstep import fly_lockstep
from tests.support.ports import free_tcp_port

RATE_HZ = 2.0


@pytest.mark.realtime
def test_a_flight_publishes_camera_jpegs_with_their_tiles_at_the_rate(tmp_path: Path) -> None:
    async def main() -> tuple[list[dict[str, object]], float]:
        port = free_tcp_port()
        collector = Collector()
        async with ZenohBus(bus_params(port, require_operator_key=False)) as bus:
            session = await asyncio.to_thread(other_session, port)
            try:
                session.declare_subscriber(schema.topic_key("drone1", "camera"), collector)
                await asyncio.sleep(0.3)  # the subscription reaches the bus's session
                flown = await fly_lockstep(tmp_path, bus=bus, camera_rate_hz=RATE_HZ)
                await asyncio.sleep(0.5)  # the last puts arrive
            finally:
                session.close()  # type: ignore[no-untyped-call]
        end = next(r for r in flown.records if r["kind"] == "end")
        return [payload for _, payload in collector.samples], float(end["t_s"])

    payloads, flight_s = asyncio.run(main())
    # Frames come at the camera's rate in lockstep, so a shot is late by at most one frame.
    assert RATE_HZ * flight_s * 0.85 <= len(payloads) <= RATE_HZ * flight_s + 1
    times = [float(p["time_s"]) for p in payloads]  # type: ignore[arg-type]
    assert times == sorted(times)
    with_tiles = 0
    for payload in payloads:
        assert payload["schema"] == schema.CAMERA and payload["format"] == "jpeg"
        jpeg = base64.b64decode(str(payload["jpeg_base64"]))
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_UNCHANGED)
        assert image is not None
        assert image.shape[:2] == (payload["height_px"], payload["width_px"])
        tiles = payload["tiles"]
        assert isinstance(tiles, list)
        fix = payload["fix"]
        if fix is None:  # on the floor, taking off: nothing read, nothing drawn
            assert tiles == []
            continue
        assert isinstance(fix, dict)
        codes = [tuple(t["code"]) for t in tiles]
        assert tuple(fix["tile"]) in codes  # the tile the fix is nearest is drawn
        assert sum(bool(t["read"]) for t in tiles) == fix["tiles_seen"]  # and each one it read
        for tile in tiles:
            corners = np.array(tile["corners_px"])
            assert corners.shape == (4, 2)
            assert (corners >= 0).all() and (corners[:, 0] <= image.shape[1] - 1).all()
            assert (corners[:, 1] <= image.shape[0] - 1).all()
        with_tiles += 1
    assert with_tiles > len(payloads) / 2  # most of the flight is over the tiles


def test_rate_zero_is_off_and_the_rate_is_bounded() -> None:
    assert camera_feed(LocalizationConfig(), 0.0) is None
    assert BusParams().camera_rate_hz == RATE_HZ  # low by default: configs/default.toml
    for bad in (-1.0, 16.0, float("nan")):
        with pytest.raises((InputError, ValueError), match="camera_rate_hz"):
            BusParams(camera_rate_hz=bad)
