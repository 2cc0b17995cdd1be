"""`groundstation replay LOG --view`: a flight log played back into the live page, with real
parts: the real view server on a free loopback port, a real aiohttp WebSocket client as the
page, and (`realtime`) a lockstep flight's own log replayed by the real program.
tests/view/test_browser.py watches a replay in headless Chromium."""

from __future__ import annotations

import asyncio
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from groundstation.bus import schema
from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.setup import load_setup
from groundstation.view import SPEEDS
from groundstation.view.playback import NOT_COMMANDED, Playback, Timed, due_s, timeline
from groundstation.view.server import PAGE_QUEUE, ViewServer, room_payload
from tests.support.paths import CONFIGS

RECEIVE_TIMEOUT_S = 10.0
EVENTS = schema.topic_key("drone1", "events")
STATE = schema.topic_key("drone1", "state")


def _server(items: list[Timed], speed: float) -> tuple[ViewServer, Playback]:
    setup = load_setup(CONFIGS / "fig14_room.toml")
    playback = Playback(items, speed)
    return ViewServer(room_payload(setup.scenario, setup.localization.pattern), playback,
                      port=0), playback


def _event(t_s: float) -> Timed:
    return Timed(t_s, EVENTS, schema.event_payload(vehicle="drone1", time_s=t_s,
                                                   unix_time_s=1.8e9 + t_s, kind="phase",
                                                   message=f"at {t_s:g} s"))


async def _messages(ws: aiohttp.ClientWebSocketResponse, count: int) -> list[dict[str, Any]]:
    async with asyncio.timeout(RECEIVE_TIMEOUT_S):
        return [json.loads(await ws.receive_str()) for _ in range(count)]


def test_the_schedule_is_the_log_time_over_the_speed() -> None:
    times = [12.0, 12.5, 14.0, 45.8]
    assert [due_s(t, 12.0, SPEEDS["1x"]) for t in times] == [0.0, 0.5, 2.0, pytest.approx(33.8)]
    assert [due_s(t, 12.0, SPEEDS["4x"]) for t in times] == [0.0, 0.125, 0.5,
                                                             pytest.approx(8.45)]
    assert [due_s(t, 12.0, SPEEDS["max"]) for t in times] == [0.0] * 4


async def test_the_play_waits_for_a_page_keeps_the_pace_and_commands_nothing() -> None:
    items = [_event(10.0 + 0.25 * k) for k in range(5)]  # one second of log time
    server, playback = _server(items, SPEEDS["1x"])
    async with server, aiohttp.ClientSession() as client:
        await asyncio.sleep(0.5)  # nobody watches yet: nothing is played
        assert playback.played == 0
        connecting = time.monotonic()  # the play begins after this, once the page is open
        async with client.ws_connect(f"{server.url}ws") as ws:
            room, *played = await _messages(ws, 1 + len(items))
            took_s = time.monotonic() - connecting
            assert room["key"] == "room"
            assert [m["payload"]["time_s"] for m in played] == [i.t_s for i in items]
            # Paced by the log's time: never early (a loaded machine may only make it late).
            assert took_s >= 1.0 - 0.01
            await asyncio.wait_for(playback.finished.wait(), RECEIVE_TIMEOUT_S)
            await ws.send_json({"command": "goal", "vehicle": "drone1", "x_m": 1.0,
                                "y_m": 1.0, "id": "page-1"})
            (reply,) = await _messages(ws, 1)
            assert reply["key"] == "reply"
            assert reply["payload"] == {"schema": "groundstation.view.reply/1", "id": "page-1",
                                        "command": "goal", "vehicle": "drone1",
                                        "error": NOT_COMMANDED}
        # A page that opens after the end gets the room and what was played, as live.
        async with client.ws_connect(f"{server.url}ws") as late:
            keys = [m["key"] for m in await _messages(late, 1 + len(items))]
            assert keys == ["room"] + [EVENTS] * len(items)


async def test_at_max_speed_the_page_gets_every_payload() -> None:
    """Far more than a page's queue holds, played at once: the play waits for the page."""
    items = [_event(k / 15) for k in range(8 * PAGE_QUEUE)]
    server, playback = _server(items, SPEEDS["max"])
    async with (server, aiohttp.ClientSession() as client,
                client.ws_connect(f"{server.url}ws") as ws):
        messages = await _messages(ws, 1 + len(items))
        assert [m["payload"]["time_s"] for m in messages[1:]] == [
            round(i.t_s, 3) for i in items]
        assert playback.played == len(items)


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A lockstep flight of the default room (a re-plan, the emulator's truth): its log."""
    out = tmp_path_factory.mktemp("flight")
    subprocess.run([sys.executable, "-m", "groundstation", "fly", "--fast", "--no-zenoh",
                    "--out", str(out)], capture_output=True, timeout=180, check=True)
    return out / "flight.jsonl"


@pytest.mark.realtime  # a lockstep flight first: about 5 s
def test_a_flight_log_plays_as_what_the_flight_published(flight: Path) -> None:
    records = list(read_flight_log(flight))
    played = timeline(records, str(flight))
    assert [p.t_s for p in played] == sorted(r["t_s"] for r in records
                                             if r["kind"] in ("tick", "path", "obstacles",
                                                              "event", "truth"))
    by_key: dict[str, list[dict[str, Any]]] = {}
    for p in played:
        by_key.setdefault(p.key, []).append(p.payload)
    ticks = [r for r in records if r["kind"] == "tick"]
    states = by_key[STATE]
    assert len(states) == len(ticks)
    assert {s["schema"] for s in states} == {schema.STATE}
    assert [s["phase"] for s in states] == [t["phase"] for t in ticks]
    # The tick figures, counted tick by tick, end at the summary's.
    summary = next(r for r in records if r["kind"] == "summary")
    last = states[-1]["tick"]
    assert (last["count"], last["overruns"], last["compute_ms_p99"], last["latency_ms_p99"]) == (
        summary["ticks"], summary["overruns"], summary["tick_compute_ms_p99"],
        summary["latency_ms_p99"])
    paths = by_key[schema.topic_key("drone1", "path")]
    logged = [r for r in records if r["kind"] == "path"]
    assert [(p["revision"], p["reason"]) for p in paths] == [
        (r["revision"], r["reason"]) for r in logged]
    assert len(paths) >= 2 and paths[0]["reason"] == "plan"  # the plan, then a re-plan
    obstacles = by_key[schema.topic_key("drone1", "obstacles")]
    assert all(len(o["known"]) == 3 and o["inflation_m"] == 0.25 for o in obstacles)
    assert obstacles[-1]["sensed"]
    truth = by_key["sim/drone1/truth"]
    assert len(truth) == sum(r["kind"] == "truth" for r in records)
    assert {t["schema"] for t in truth} == {"sim_bridge.truth/1"}


@pytest.mark.realtime  # a lockstep flight, then a program that replays it
async def test_replay_view_plays_the_flight_into_the_page(flight: Path, tmp_path: Path) -> None:
    proc = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "groundstation", "replay", str(flight), "--png",
        str(tmp_path / "replay.png"), "--view", "--view-port", "0", "--speed", "max",
        "--serve-after-s", "0", stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    assert proc.stderr is not None and proc.stdout is not None
    line = (await asyncio.wait_for(proc.stderr.readline(), 60.0)).decode()
    found = re.match(r"view: (http://127\.0\.0\.1:\d+/) \(replaying .* at max", line)
    assert found, line
    messages: list[dict[str, Any]] = []
    async with aiohttp.ClientSession() as client, client.ws_connect(f"{found[1]}ws") as ws:
        await ws.send_json({"command": "land", "vehicle": "drone1", "id": "page-1"})
        async for incoming in ws:  # until the server closes, after the play
            messages.append(json.loads(incoming.data))
    rest = (await asyncio.wait_for(proc.stderr.read(), 60.0)).decode()
    assert await proc.wait() == 0, rest
    assert "payloads played" in rest
    assert "outcome: reached" in (await proc.stdout.read()).decode()

    assert messages[0]["key"] == "room"
    assert messages[0]["payload"]["room"] == {"x_min_m": 0.0, "x_max_m": 3.5, "y_min_m": 0.0,
                                              "y_max_m": 3.5}
    reply = next(m["payload"] for m in messages if m["key"] == "reply")
    assert reply["error"] == NOT_COMMANDED and "answer" not in reply
    states = [m["payload"] for m in messages if m["key"] == STATE]
    times = [s["time_s"] for s in states]
    assert times == sorted(times) and len(states) > 400
    shown = [(s["pose"]["x_m"], s["pose"]["y_m"]) for s in states
             if s["pose"]["x_m"] is not None]
    assert math.dist(shown[0], (0.5, 0.5)) < 0.1 and math.dist(shown[-1], (3.0, 3.0)) < 0.1
    assert len(set(shown)) > 100
    assert states[-1]["phase"] == "landed"
    revisions = [m["payload"]["revision"] for m in messages
                 if m["key"] == schema.topic_key("drone1", "path")]
    assert revisions == [r["revision"] for r in read_flight_log(flight) if r["kind"] == "path"]
    assert len(revisions) >= 2
    assert any(m["key"] == "sim/drone1/truth" for m in messages)
