"""`groundstation watch` shows every vehicle and what each one tracks that moves (the
`moving` key), against a real bus on a loopback port."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator

import pytest

from groundstation.bus import schema
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.commands import watch
from groundstation.flight.moving import MovingObstacle
from tests.bus.test_schema import report
from tests.bus.zenoh_fixtures import bus_params
from tests.commands.test_watch import watch_args
from tests.support.ports import free_tcp_port

PEER_B = MovingObstacle(key="peer:b", x_m=2.4, y_m=1.75, vx_mps=-0.3, vy_mps=0.0,
                        radius_m=0.2, sigma_m=0.02, seen_s=9.9)
BOX = MovingObstacle(key="track:1", x_m=1.75, y_m=0.5, vx_mps=0.0, vy_mps=0.3, radius_m=0.25,
                     sigma_m=0.05, seen_s=9.5)


@contextlib.asynccontextmanager
async def two_vehicles(port: int) -> AsyncIterator[None]:
    """a and b's states at 15 Hz; a's `moving`: b and a box, predicted 3 s ahead."""
    async with ZenohBus(bus_params(port)) as bus:

        async def loop() -> None:
            while True:
                for name, x in (("a", 1.1), ("b", 2.4)):
                    bus.publish(schema.topic_key(name, "state"),
                                schema.state_payload(report(vehicle=name, x_m=x)))
                bus.publish(schema.topic_key("a", "moving"), schema.moving_payload(
                    vehicle="a", time_s=10.0, now_s=10.0, tracked=[
                        (o, [(t, o.x_m + o.vx_mps * t, o.y_m + o.vy_mps * t, o.radius_m)
                             for t in (0.0, 1.5, 3.0)]) for o in (PEER_B, BOX)]))
                await asyncio.sleep(1 / 15)

        task = asyncio.ensure_future(loop())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


async def test_every_vehicle_and_what_it_tracks_with_its_prediction(
        capsys: pytest.CaptureFixture[str]) -> None:
    port = free_tcp_port()
    async with two_vehicles(port):
        args = watch_args("--connect", f"tcp/127.0.0.1:{port}", "--duration-s", "1.5",
                          "--rate-hz", "2")
        assert await asyncio.to_thread(watch.run, args) == 0
    lines = capsys.readouterr().out.splitlines()
    last = lines[-4:]  # the newest picture: a, its two tracks, b
    assert last[0].startswith("a            follow") and last[3].startswith("b            ")
    assert last[1].startswith("  tracks peer:b ")
    assert "x   2.40 y   1.75 m  v -0.30  0.00 m/s  r 0.20 m  sigma 0.020 m  age 0.1 s" in last[1]
    assert last[1].endswith("-> x   1.50 y   1.75 m in 3.0 s")
    assert last[2].startswith("  tracks track:1 ") and last[2].endswith(
        "-> x   1.75 y   1.40 m in 3.0 s")


async def test_json_mode_prints_the_moving_messages_too(
        capsys: pytest.CaptureFixture[str]) -> None:
    port = free_tcp_port()
    async with two_vehicles(port):
        args = watch_args("--connect", f"tcp/127.0.0.1:{port}", "--json", "--count", "10")
        assert await asyncio.to_thread(watch.run, args) == 0
    out, err = capsys.readouterr()
    messages = [json.loads(line) for line in out.splitlines()]
    assert {m["schema"] for m in messages} == {schema.STATE, schema.MOVING}
    assert sum(m["schema"] == schema.STATE for m in messages) == 10  # --count counts states
    moving = next(m for m in messages if m["schema"] == schema.MOVING)
    assert [o["key"] for o in moving["objects"]] == ["peer:b", "track:1"]
    assert "10 state messages from a" in err
