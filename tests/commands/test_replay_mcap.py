"""`groundstation replay flight.mcap` draws the plot and prints the summary the flight log
gives, and `groundstation fly --foxglove` serves the flight live on Foxglove's WebSocket
protocol to a plain WebSocket client."""

from __future__ import annotations

import asyncio
import json
import struct
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import websockets
from mcap.reader import make_reader
from websockets.typing import Subprotocol

from groundstation.cli import main
from groundstation.runtime.mcap_log import TOPICS, FlightMcap
from tests.runtime.test_mcap_log import flight_records, write_flight
from tests.support.ports import free_tcp_port

# The SDK's server speaks the successor of `foxglove.websocket.v1` under this name.
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # the server's binary opcode for a message on a subscription


def _replayed(log: Path, png: Path, capsys: pytest.CaptureFixture[str]) -> dict[str, Any]:
    assert main(["replay", str(log), "--json", "--png", str(png)]) == 0
    summary: dict[str, Any] = json.loads(capsys.readouterr().out)
    return summary


def test_replay_of_the_mcap_is_the_replay_of_the_flight_log(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_flight(tmp_path)
    from_log = _replayed(tmp_path / "flight.jsonl", tmp_path / "a.png", capsys)
    from_mcap = _replayed(tmp_path / "flight.mcap", tmp_path / "b.png", capsys)
    assert from_mcap["log"] == str(tmp_path / "flight.mcap")
    assert ({k: v for k, v in from_mcap.items() if k not in ("log", "plot")}
            == {k: v for k, v in from_log.items() if k not in ("log", "plot")})
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


async def _watch_live(port: int, enough: Callable[[Counter[str]], bool]
                      ) -> tuple[set[str], Counter[str]]:
    """Connect (retrying until the server is up), subscribe to every channel advertised,
    count the messages per topic until `enough` of them came; the topics advertised and the
    counts."""
    for _ in range(200):
        try:
            socket = await websockets.connect(f"ws://127.0.0.1:{port}",
                                              subprotocols=[Subprotocol(SUBPROTOCOL)])
            break
        except OSError:
            await asyncio.sleep(0.05)
    else:
        raise AssertionError("no Foxglove server")
    topics: dict[int, str] = {}
    received: Counter[str] = Counter()
    async with socket:
        assert socket.subprotocol == SUBPROTOCOL
        async for frame in socket:
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "advertise":
                    channels = {c["id"]: c["topic"] for c in message["channels"]}
                    topics.update(channels)
                    await socket.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": cid, "channelId": cid} for cid in channels]}))
                continue
            opcode, subscription = struct.unpack_from("<BI", frame)
            if opcode == MESSAGE_DATA:
                received[topics[subscription]] += 1
                if enough(received):
                    break
    return set(topics.values()), received


@pytest.mark.realtime  # a whole lockstep flight: about 10 s
async def test_fly_serves_foxglove_live_and_writes_an_mcap_replay_reads(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    port, out = free_tcp_port(), tmp_path / "flight"
    flight = asyncio.create_task(asyncio.to_thread(main, [
        "fly", "--fast", "--no-zenoh", "--json", "--out", str(out),
        "--foxglove", f"127.0.0.1:{port}"]))
    topics, received = await asyncio.wait_for(
        _watch_live(port, lambda received: received[TOPICS["pose"]] >= 20), timeout=120)
    assert await flight == 0
    assert set(TOPICS.values()) <= topics and received[TOPICS["pose"]] == 20
    printed = capsys.readouterr()
    assert f"foxglove: ws://127.0.0.1:{port}" in printed.err
    flown = json.loads(printed.out)
    replayed = _replayed(out / "flight.mcap", tmp_path / "again.png", capsys)
    assert ({k: v for k, v in replayed.items() if k not in ("log", "plot")}
            == {k: v for k, v in flown.items() if k not in ("log", "plot")})


async def test_a_viewer_that_connects_late_gets_the_scene_as_it_stands(tmp_path: Path) -> None:
    """The room, the path and the obstacles are logged once each, before the viewer comes:
    its subscription to `/scene` gets them again, and the file keeps its scene."""
    port = free_tcp_port()
    mcap = FlightMcap(tmp_path / "flight.mcap", live=("127.0.0.1", port))
    try:
        for record in flight_records():
            mcap.add(record, json.dumps(record).encode())
        _topics, received = await asyncio.wait_for(
            _watch_live(port, lambda received: received[TOPICS["scene"]] >= 3), timeout=10)
    finally:
        mcap.close()
    assert received[TOPICS["scene"]] == 3  # room, path, obstacles; nothing else was logged
    with (tmp_path / "flight.mcap").open("rb") as stream:
        scenes = [message for _, channel, message in make_reader(stream).iter_messages()
                  if channel.topic == TOPICS["scene"]]
    assert len(scenes) == 6  # the three as they came, and again for the viewer
    stamps = [message.log_time for message in scenes]
    assert stamps == sorted(stamps)
