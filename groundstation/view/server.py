"""The live map's server: one static page and a WebSocket, on 127.0.0.1, fed by the zenoh bus.

It opens its own zenoh client session (as every operator tool does: docs/zenoh-schema.md),
subscribes to every vehicle's `state`, `path`, `obstacles` and `events` and to the emulator's
`sim/<vehicle>/truth`, and forwards each payload to every open page as `{"key", "payload"}`.
A page that connects late first gets the room (from the scenario: the bus does not carry it),
the paths, maps and events so far, and the latest state and truth of each vehicle.

The page sends operator commands (`goal`, `land`, `abort`) as `{"command", "vehicle", "x_m",
"y_m", "id"}`; the server signs them with the operator key, as `groundstation cmd` does, and
sends back the ground station's reply. Because whoever reaches the socket commands the drone,
requests must name a loopback host (no DNS rebinding) and a WebSocket must come from this
page's own origin (no other site open in the browser can command).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections import deque
from collections.abc import Awaitable, Callable, Sequence
from importlib import resources
from types import TracebackType
from typing import Any, Self

import zenoh
from aiohttp import WSCloseCode, WSMsgType, web

from groundstation.bus import schema
from groundstation.bus.zenoh_bus import open_client
from groundstation.commands.cmd import command_body, send_signed
from groundstation.errors import InputError
from groundstation.runtime.setup import FlightSetup
from groundstation.view import DEFAULT_PORT

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
ROOM_SCHEMA = "groundstation.view.room/1"
REPLY_SCHEMA = "groundstation.view.reply/1"
TOPICS = ("state", "path", "obstacles", "events")
TRUTH_KEYS = "sim/*/truth"
PAGE_COMMANDS: tuple[schema.CommandKind, ...] = ("goal", "land", "abort")  # never kill
HISTORY_KEPT = 500  # paths, maps and events replayed to a page that connects late
PAGE_QUEUE = 256  # messages waiting for a slow page before its oldest are dropped
SHUTDOWN_S = 1.0  # at the end, requests and pages still open get this long
STATIC_FILES = {"/": ("index.html", "text/html"), "/view.js": ("view.js", "text/javascript"),
                "/view.css": ("view.css", "text/css")}
LOOPBACK_NAMES = ("127.0.0.1", "localhost")


def room_payload(setup: FlightSetup) -> dict[str, Any]:
    """What the page draws before anything flies: the room, the tile grid, start and goal."""
    scenario, floor = setup.scenario, setup.localization.pattern
    room = scenario.room
    return {"schema": ROOM_SCHEMA, "name": scenario.name,
            "room": {"x_min_m": room.x_min_m, "x_max_m": room.x_max_m,
                     "y_min_m": room.y_min_m, "y_max_m": room.y_max_m},
            "tiles": {"count_x": floor.tiles_x, "count_y": floor.tiles_y,
                      "spacing_m": floor.spacing_m, "side_m": floor.tile_side_m},
            "start": dict(zip(("x_m", "y_m"), scenario.mission.start, strict=True)),
            "goal": dict(zip(("x_m", "y_m"), scenario.mission.goal, strict=True))}


def _message(key: str, payload: object) -> str:
    return json.dumps({"key": key, "payload": payload}, separators=(",", ":"))


class ViewServer:
    """The page's server beside a flight or on its own (`async with`); `url` once entered."""

    def __init__(self, room: dict[str, Any], *, connect: Sequence[str], operator_key: bytes,
                 port: int = DEFAULT_PORT, zenoh_config_file: str = "") -> None:
        self._room = _message("room", room)
        self._connect = list(connect)
        self._key = operator_key
        self._port = port
        self._zenoh_config_file = zenoh_config_file
        self._history: deque[str] = deque(maxlen=HISTORY_KEPT)
        self._latest: dict[str, str] = {}  # state and truth: only the newest matters
        self._pages: dict[web.WebSocketResponse, asyncio.Queue[str]] = {}
        self._session: zenoh.Session | None = None
        self._subscribers: list[zenoh.Subscriber[None]] = []
        self._runner: web.AppRunner | None = None
        self.url = ""
        self.forwarded = 0  # bus payloads passed on (to the pages open then)
        self.malformed = 0  # bus payloads that were not JSON objects

    async def __aenter__(self) -> Self:
        loop = asyncio.get_running_loop()
        self._session = await asyncio.to_thread(open_client, self._connect,
                                                self._zenoh_config_file)

        def on_sample(sample: zenoh.Sample) -> None:  # zenoh's thread
            with contextlib.suppress(RuntimeError):  # the loop closed: nobody is watching
                loop.call_soon_threadsafe(self._forward, str(sample.key_expr),
                                          sample.payload.to_bytes())

        keys = [f"{schema.KEY_ROOT}/*/{topic}" for topic in TOPICS] + [TRUTH_KEYS]
        self._subscribers = [self._session.declare_subscriber(k, on_sample) for k in keys]
        app = web.Application(middlewares=[_loopback_only])
        for route, (name, content_type) in STATIC_FILES.items():
            app.router.add_get(route, _static(name, content_type))
        app.router.add_get("/ws", self._socket)
        self._runner = web.AppRunner(app, access_log=None, shutdown_timeout=SHUTDOWN_S)
        await self._runner.setup()
        site = web.TCPSite(self._runner, HOST, self._port)
        try:
            await site.start()
        except OSError as exc:
            await self.__aexit__(None, None, None)
            raise InputError(f"view: cannot serve on {HOST}:{self._port}: "
                             f"{exc.strerror or exc}") from None
        port = self._runner.addresses[0][1]
        self.url = f"http://{HOST}:{port}/"
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None,
                        exc: BaseException | None, tb: TracebackType | None) -> None:
        for ws in list(self._pages):  # a page keeps its picture and retries
            await ws.close(code=WSCloseCode.GOING_AWAY, message=b"the ground station stopped")
        if self._runner is not None:
            await self._runner.cleanup()
        for subscriber in self._subscribers:
            subscriber.undeclare()  # type: ignore[no-untyped-call]
        if self._session is not None:
            await asyncio.to_thread(self._session.close)

    def _forward(self, key: str, raw: bytes) -> None:
        try:
            payload = json.loads(raw)
        except (ValueError, UnicodeDecodeError):
            payload = None
        if not isinstance(payload, dict):
            self.malformed += 1
            return
        message = _message(key, payload)
        if key.endswith(("/state", "/truth")):
            self._latest[key] = message
        else:
            self._history.append(message)
        self.forwarded += 1
        for page in self._pages.values():
            _put_dropping_oldest(page, message)

    async def _socket(self, request: web.Request) -> web.StreamResponse:
        origin = request.headers.get("Origin")
        if origin is not None and origin != f"http://{request.host}":
            raise web.HTTPForbidden(text=f"origin {origin} may not use this page's socket")
        # A page gone silent is noticed within the heartbeat; closing waits SHUTDOWN_S for it.
        ws = web.WebSocketResponse(heartbeat=10.0, timeout=SHUTDOWN_S,
                                   max_msg_size=schema.MAX_COMMAND_BYTES)
        await ws.prepare(request)
        page: asyncio.Queue[str] = asyncio.Queue(maxsize=PAGE_QUEUE)
        for message in [self._room, *self._history, *self._latest.values()]:
            _put_dropping_oldest(page, message)
        self._pages[ws] = page
        sender = asyncio.create_task(_send_all(page, ws))
        try:
            async for incoming in ws:
                if incoming.type == WSMsgType.TEXT:
                    reply = await self._command(incoming.data)
                    _put_dropping_oldest(page, _message("reply", reply))
        finally:
            self._pages.pop(ws, None)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender
        return ws

    async def _command(self, text: str) -> dict[str, Any]:
        """Sign and send one of the page's commands; the ground station's reply, or why not."""
        request: Any = None
        with contextlib.suppress(ValueError):
            request = json.loads(text)
        if not isinstance(request, dict):
            return {"schema": REPLY_SCHEMA, "id": None, "error": "not a JSON object"}
        reply: dict[str, Any] = {"schema": REPLY_SCHEMA, "id": request.get("id"),
                                 "command": request.get("command"),
                                 "vehicle": request.get("vehicle")}
        kind = request.get("command")
        try:
            if kind not in PAGE_COMMANDS:
                raise InputError(f"the page sends {', '.join(PAGE_COMMANDS)}, not {kind!r}")
            vehicle = schema.check_vehicle_name(str(request.get("vehicle")))
            coordinates = ([_number(request, "x_m"), _number(request, "y_m")]
                           if kind == "goal" else [])
            body = command_body(kind, coordinates)
            if self._session is None:
                raise InputError("the bus is closed")
            # zenoh's query blocks until the reply: in a thread, never on the flight's loop.
            reply["answer"] = await asyncio.to_thread(send_signed, self._session, self._key,
                                                      vehicle, kind, body)
        except (InputError, ValueError) as exc:
            reply["error"] = str(exc)
        return reply


def _number(request: dict[str, Any], name: str) -> float:
    value = request.get(name)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{name} must be a number")
    return float(value)


def _put_dropping_oldest(page: asyncio.Queue[str], message: str) -> None:
    if page.full():  # a page that cannot keep up loses old updates, never the newest
        page.get_nowait()
    page.put_nowait(message)


async def _send_all(page: asyncio.Queue[str], ws: web.WebSocketResponse) -> None:
    while not ws.closed:
        await ws.send_str(await page.get())


def _static(name: str, content_type: str) -> Callable[[web.Request], Awaitable[web.Response]]:
    body = (resources.files("groundstation.view") / "static" / name).read_bytes()

    async def serve(_request: web.Request) -> web.Response:
        return web.Response(body=body, content_type=content_type, charset="utf-8",
                            headers={"Cache-Control": "no-store"})

    return serve


@web.middleware
async def _loopback_only(request: web.Request,
                         handler: Callable[[web.Request], Awaitable[web.StreamResponse]],
                         ) -> web.StreamResponse:
    """Refuse a Host that is not loopback: a page of another site, rebound to 127.0.0.1 by
    its DNS, must not read the state or reach the operator's socket."""
    if request.host.rsplit(":", 1)[0] not in LOOPBACK_NAMES:
        raise web.HTTPMisdirectedRequest(text=f"host {request.host} is not served here")
    return await handler(request)
