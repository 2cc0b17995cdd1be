"""The live map's server: one static page and a WebSocket, on 127.0.0.1, fed by a source.

The source passes the payloads of the zenoh bus's keys to `ViewServer.forward`: the bus itself
(`bus_source.BusSource`: every vehicle's `state`, `path`, `obstacles`, `moving`, `events`,
`camera` and the emulator's `sim/<vehicle>/truth`), or a flight log played back
(`playback.Playback`, for `groundstation replay --view`). Each payload goes to every open
page as `{"key", "payload"}`.
A page that connects late first gets the room (from the scenario: the bus does not carry it),
the paths, maps and events so far, and the latest state, truth, camera frame and moving
objects of each vehicle.

The page sends operator commands (`goal`, `land`, `abort`) as `{"command", "vehicle", "x_m",
"y_m", "id"}`; the server checks them and hands them to the source (the bus's signs them with
the operator key, as `groundstation cmd` does), then sends back the reply or why there is
none. Because whoever reaches the socket commands the drone, requests must name a loopback
host (no DNS rebinding) and a WebSocket must come from this page's own origin (no other site
open in the browser can command).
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
from typing import Any, Protocol, Self

from aiohttp import WSCloseCode, WSMsgType, web

from groundstation.bus import schema
from groundstation.errors import InputError
from groundstation.localization.pattern import FloorPattern
from groundstation.scenario import Scenario
from groundstation.view import DEFAULT_PORT

log = logging.getLogger(__name__)

HOST = "127.0.0.1"
ROOM_SCHEMA = "groundstation.view.room/1"
REPLY_SCHEMA = "groundstation.view.reply/1"
PAGE_COMMANDS: tuple[schema.CommandKind, ...] = ("goal", "land", "abort")  # never kill
HISTORY_KEPT = 500  # paths, maps and events replayed to a page that connects late
PAGE_QUEUE = 256  # messages waiting for a slow page before its oldest are dropped
KEEP_UP_POLL_S = 0.005  # how often `keep_up` looks whether the pages have caught up
SHUTDOWN_S = 1.0  # at the end, requests and pages still open get this long
STATIC_FILES = {"/": ("index.html", "text/html"), "/view.js": ("view.js", "text/javascript"),
                "/view.css": ("view.css", "text/css")}
LOOPBACK_NAMES = ("127.0.0.1", "localhost")


def room_payload(scenario: Scenario, floor: FloorPattern) -> dict[str, Any]:
    """What the page draws before anything flies: the room, the tile grid, start and goal."""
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


class PayloadSource(Protocol):
    """Where the pages' payloads come from, and where their commands go."""

    async def start(self, pages: ViewServer) -> None:
        """Begin passing payloads to `pages.forward` (an InputError when it cannot)."""

    async def command(self, vehicle: str, kind: schema.CommandKind,
                      coordinates: Sequence[float]) -> dict[str, Any]:
        """The ground station's answer to a page's command, or an InputError why none."""

    async def stop(self) -> None:
        """Pass nothing more."""


class ViewServer:
    """The page's server beside a flight, on its own, or for a replay (`async with`); `url`
    once entered."""

    def __init__(self, room: dict[str, Any], source: PayloadSource, *,
                 port: int = DEFAULT_PORT) -> None:
        self._room = _message("room", room)
        self._source = source
        self._port = port
        self._history: deque[str] = deque(maxlen=HISTORY_KEPT)
        self._latest: dict[str, str] = {}  # state, truth, camera: only the newest matters
        self._pages: dict[web.WebSocketResponse, asyncio.Queue[str]] = {}
        self._runner: web.AppRunner | None = None
        self.page_opened = asyncio.Event()  # set when the first page connects
        self.url = ""
        self.forwarded = 0  # payloads passed on (to the pages open then)
        self.malformed = 0  # payloads that were not JSON objects

    async def __aenter__(self) -> Self:
        await self._source.start(self)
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
        await self._source.stop()

    def forward(self, key: str, payload: object) -> None:
        """Pass the payload of bus key `key` to every open page (one that is not a JSON object
        is counted and dropped)."""
        if not isinstance(payload, dict):
            self.malformed += 1
            return
        message = _message(key, payload)
        if key.endswith(("/state", "/truth", "/camera", "/moving")):
            self._latest[key] = message
        else:
            self._history.append(message)
        self.forwarded += 1
        for page in self._pages.values():
            _put_dropping_oldest(page, message)

    async def keep_up(self) -> None:
        """Until no open page has more than half its queue waiting: a source that could
        forward faster than the pages take it (a replay at max speed) waits here, so that no
        page drops a message."""
        await asyncio.sleep(0)  # the pages' senders first
        while any(page.qsize() > PAGE_QUEUE // 2 for page in self._pages.values()):
            await asyncio.sleep(KEEP_UP_POLL_S)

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
        self.page_opened.set()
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
        """Check one of the page's commands and hand it to the source; the ground station's
        reply, or why not."""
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
            reply["answer"] = await self._source.command(vehicle, kind, coordinates)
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
