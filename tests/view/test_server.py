"""The live map's server with real parts: the ground station's `ZenohBus` on a loopback port,
the view's own zenoh session to it, and a real aiohttp WebSocket client as the page."""

from __future__ import annotations

import asyncio
import contextlib
import json
import re
import socket
import time
from collections.abc import AsyncIterator
from typing import Any

import aiohttp
import pytest

from groundstation.bus import credential, schema
from groundstation.bus.zenoh_bus import CommandQueue, ZenohBus
from groundstation.errors import InputError
from groundstation.runtime.setup import load_setup
from groundstation.types import OperatorGoal
from groundstation.view.bus_source import BusSource
from groundstation.view.server import STATIC_FILES, ViewServer, room_payload
from tests.bus.zenoh_fixtures import other_session, serving
from tests.support.paths import CONFIGS

STATE = {"schema": schema.STATE, "vehicle": "drone1", "time_s": 12.4, "phase": "follow",
         "pose": {"x_m": 1.0, "y_m": 2.0, "z_m": 1.2, "yaw_rad": 0.5},
         "path": {"error_m": 0.03, "distance_to_goal_m": 1.5, "goal": {"x_m": 3.0, "y_m": 3.0}},
         "tick": {"count": 186, "overruns": 0, "compute_ms_p99": 8.25, "latency_ms_p99": 61.2}}
PATH = schema.path_payload(vehicle="drone1", time_s=8.1, revision=2, reason="replan",
                           waypoints=[(0.5, 0.5), (1.0, 0.6), (3.0, 3.0)], goal=(3.0, 3.0))
RECEIVE_TIMEOUT_S = 5.0


@contextlib.asynccontextmanager
async def view_of_bus() -> AsyncIterator[tuple[ZenohBus, CommandQueue, ViewServer]]:
    """A ground station's bus serving drone1's commands, and the view connected to it."""
    async with serving() as (bus, inbox, _session), view_server(bus) as view:
        await asyncio.sleep(0.3)  # the view's subscribers reach the bus
        yield bus, inbox, view


def view_server(bus: ZenohBus, port: int = 0) -> ViewServer:
    setup = load_setup(CONFIGS / "fig14_room.toml")
    key = credential.load_or_create_key(credential.default_key_path())
    return ViewServer(room_payload(setup.scenario, setup.localization.pattern),
                      BusSource(connect=bus.params.listen, operator_key=key), port=port)


async def next_message(ws: aiohttp.ClientWebSocketResponse, key: str) -> dict[str, Any]:
    """The payload of the next message on `key` (others are skipped)."""
    async with asyncio.timeout(RECEIVE_TIMEOUT_S):
        while True:
            message = json.loads(await ws.receive_str())
            if message["key"] == key:
                payload: dict[str, Any] = message["payload"]
                return payload


async def test_page_gets_the_room_then_the_bus_live_and_a_late_page_catches_up() -> None:
    async with view_of_bus() as (bus, _inbox, view), aiohttp.ClientSession() as client:
        async with client.ws_connect(f"{view.url}ws") as ws:
            room = await next_message(ws, "room")
            assert room["room"] == {"x_min_m": 0.0, "x_max_m": 3.5, "y_min_m": 0.0,
                                    "y_max_m": 3.5}
            assert room["tiles"]["count_x"] == 8 and room["tiles"]["spacing_m"] == 0.5
            # The view's subscriptions reach the bus's session a moment after it opens, and
            # the bus drops what no one is routed to yet: the state, periodic in a flight, is
            # published until seen; then the path, once, as a flight publishes it.
            state = await _until_seen(ws, bus, "state", STATE)
            assert state["pose"]["x_m"] == 1.0
            bus.publish(schema.topic_key("drone1", "path"), PATH)
            assert (await next_message(ws, "groundstation/drone1/path"))["revision"] == 2
        # The path is published once, when it changes: a page opened later still draws it.
        async with client.ws_connect(f"{view.url}ws") as late:
            keys = [json.loads(await late.receive_str())["key"] for _ in range(3)]
            assert keys == ["room", "groundstation/drone1/path", "groundstation/drone1/state"]
    assert view.forwarded >= 2 and view.malformed == 0


async def test_the_camera_is_forwarded_and_a_late_page_gets_the_newest_frame() -> None:
    def frame(sequence: int) -> dict[str, object]:
        return schema.camera_payload(
            vehicle="drone1", time_s=sequence / 2, unix_time_s=time.time(), sequence=sequence,
            width_px=2, height_px=1, jpeg_base64="/9j/", fix=None,
            tiles=[((1, 2), [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], True)])

    async with view_of_bus() as (bus, _inbox, view), aiohttp.ClientSession() as client:
        async with client.ws_connect(f"{view.url}ws") as ws:
            shown = await _until_seen(ws, bus, "camera", frame(1))
            assert shown["tiles"][0] == {"code": [1, 2], "corners_px": [[0.0, 0.0], [1.0, 0.0],
                                                                        [1.0, 1.0], [0.0, 1.0]],
                                         "read": True}
            bus.publish(schema.topic_key("drone1", "camera"), frame(2))
            assert (await next_message(ws, "groundstation/drone1/camera"))["sequence"] == 2
        async with client.ws_connect(f"{view.url}ws") as late:  # the newest only, not all
            messages = [json.loads(await late.receive_str()) for _ in range(2)]
            assert [m["key"] for m in messages] == ["room", "groundstation/drone1/camera"]
            assert messages[1]["payload"]["sequence"] == 2


async def _until_seen(ws: aiohttp.ClientWebSocketResponse, bus: ZenohBus, topic: schema.Topic,
                      payload: dict[str, Any]) -> dict[str, Any]:
    """Publish `payload` on `topic` every 50 ms until the page gets it; what it got."""
    key = schema.topic_key("drone1", topic)

    async def publishing() -> None:
        while True:
            bus.publish(key, payload)
            await asyncio.sleep(0.05)

    publisher = asyncio.create_task(publishing())
    try:
        return await next_message(ws, key)
    finally:
        publisher.cancel()


async def test_emulator_truth_is_forwarded_and_a_malformed_payload_is_not() -> None:
    async with view_of_bus() as (bus, _inbox, view), aiohttp.ClientSession() as client:
        simulator = await asyncio.to_thread(other_session, int(bus.params.listen[0].rsplit(":")[1]))
        try:
            async with client.ws_connect(f"{view.url}ws") as ws:
                await next_message(ws, "room")
                await asyncio.sleep(0.3)  # the simulator's session joins the view's
                simulator.put("sim/drone1/truth", b"[not, json")
                simulator.put("sim/drone1/truth", json.dumps(
                    {"schema": "sim_bridge.truth/1", "vehicle": "drone1", "x_m": 1.01,
                     "y_m": 1.98, "yaw_rad": 0.49}))
                assert (await next_message(ws, "sim/drone1/truth"))["x_m"] == 1.01
        finally:
            simulator.close()  # type: ignore[no-untyped-call]
    assert view.malformed == 1


async def test_a_goal_from_the_page_is_signed_accepted_and_queued() -> None:
    async with (view_of_bus() as (_bus, inbox, view), aiohttp.ClientSession() as client,
                client.ws_connect(f"{view.url}ws") as ws):
        await ws.send_json({"command": "goal", "vehicle": "drone1", "x_m": 2.5,
                            "y_m": 1.5, "id": "page-1"})
        reply = await next_message(ws, "reply")
        assert reply["id"] == "page-1" and "error" not in reply
        assert reply["answer"]["accepted"] is True, reply
        command = inbox.poll()
        assert isinstance(command, OperatorGoal)
        assert (command.x_m, command.y_m) == (2.5, 1.5)
        await ws.send_json({"command": "land", "vehicle": "drone1", "id": "page-2"})
        assert (await next_message(ws, "reply"))["answer"]["accepted"] is True


@pytest.mark.parametrize(("request_", "error"), [
    ({"command": "kill", "vehicle": "drone1"}, "not 'kill'"),
    ({"command": "goal", "vehicle": "drone1", "x_m": "2", "y_m": 1}, "x_m must be a number"),
    ({"command": "goal", "vehicle": "drone1", "x_m": 1e999, "y_m": 1}, "two finite numbers"),
    ({"command": "land", "vehicle": "../x"}, "vehicle"),
])
async def test_what_the_page_may_not_send_is_answered_and_never_reaches_the_bus(
        request_: dict[str, Any], error: str) -> None:
    async with (view_of_bus() as (_bus, inbox, view), aiohttp.ClientSession() as client,
                client.ws_connect(f"{view.url}ws") as ws):
        await ws.send_str(json.dumps(request_))
        reply = await next_message(ws, "reply")
        assert error in reply["error"] and "answer" not in reply
        assert inbox.poll() is None


async def test_another_origin_or_host_is_refused() -> None:
    async with view_of_bus() as (_bus, _inbox, view), aiohttp.ClientSession() as client:
        with pytest.raises(aiohttp.WSServerHandshakeError) as refused:
            await client.ws_connect(f"{view.url}ws", origin="http://evil.example")
        assert refused.value.status == 403
        port = view.url.rstrip("/").rsplit(":", 1)[1]
        async with client.get(view.url, headers={"Host": f"rebound.example:{port}"}) as page:
            assert page.status == 421


async def test_the_page_is_served_whole_with_nothing_fetched_from_elsewhere() -> None:
    async with view_of_bus() as (_bus, _inbox, view), aiohttp.ClientSession() as client:
        for route, (name, content_type) in STATIC_FILES.items():
            async with client.get(view.url.rstrip("/") + route) as response:
                assert response.status == 200, name
                assert response.content_type == content_type
                text = await response.text()
                # The SVG namespace is a name, not a fetch; any other URL would be one.
                urls = set(re.findall(r"https?://[^\s\"'`)]+", text))
                assert urls <= {"http://www.w3.org/2000/svg"}, (name, urls)


async def test_stopping_closes_the_open_pages_at_once() -> None:
    async with serving() as (bus, _inbox, _session), aiohttp.ClientSession() as client:
        async with view_server(bus) as view:
            ws = await client.ws_connect(f"{view.url}ws")
            await next_message(ws, "room")
            stopping_s = time.monotonic()
        assert time.monotonic() - stopping_s < 1.0  # not the server's shutdown timeout
        closing = await ws.receive()
        assert closing.type == aiohttp.WSMsgType.CLOSE, closing
        assert closing.data == aiohttp.WSCloseCode.GOING_AWAY, closing


async def test_a_port_in_use_is_an_input_error_naming_it() -> None:
    async with serving() as (bus, _inbox, _session):
        with socket.socket() as taken:
            taken.bind(("127.0.0.1", 0))
            taken.listen()
            port = taken.getsockname()[1]
            with pytest.raises(InputError, match=f"cannot serve on 127.0.0.1:{port}"):
                async with view_server(bus, port):
                    pass
