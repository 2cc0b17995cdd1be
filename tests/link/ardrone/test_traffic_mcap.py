"""An AR.Drone flight's raw traffic in flight.mcap: the adapter against the emulator in real
time over loopback sockets, recording into a real `FlightMcap`, read back with `mcap`."""

from __future__ import annotations

import json
import time
from collections import defaultdict
from dataclasses import fields
from pathlib import Path

import pytest
from mcap.reader import make_reader

from groundstation.link.ardrone.adapter import ArdroneUdpLink
from groundstation.link.ardrone.navdata import NavdataCounters, NavdataDecoder
from groundstation.runtime.mcap_log import ARDRONE_TOPICS, FlightMcap
from groundstation.types import Command
from tests.link.ardrone.test_adapter import fly_for
from tests.sim_bridge.ardrone_emulator import TEST_LINK, running_emulator

pytestmark = pytest.mark.realtime


async def test_a_flight_s_at_commands_navdata_and_pave_headers_are_recorded(
        tmp_path: Path) -> None:
    mcap = FlightMcap(tmp_path / "flight.mcap")
    start_ns = time.time_ns()
    async with running_emulator() as emulator:
        link = ArdroneUdpLink.from_uri(emulator.uri(), TEST_LINK, traffic=mcap.record_link)
        async with link:
            await link.takeoff(timeout=10.0)
            await fly_for(link, Command(forward=0.2), 1.0)
            await link.land(timeout=10.0)
        counters = dict(link.counters)
    mcap.close()
    end_ns = time.time_ns()
    assert mcap.failure is None

    topic_of = {topic: stream for stream, (topic, _, _) in ARDRONE_TOPICS.items()}
    got: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    with (tmp_path / "flight.mcap").open("rb") as stream:
        for schema, channel, message in make_reader(stream).iter_messages(log_time_order=False):
            name = topic_of[channel.topic]
            assert (channel.message_encoding, schema and schema.name) == (
                ARDRONE_TOPICS[name][1], ARDRONE_TOPICS[name][2].name)
            got[name].append((message.log_time, bytes(message.data)))

    # Every datagram the link counted went in, each when it went out or came in.
    assert len(got["at"]) == counters["at_datagrams"] > 30
    navdata_packets = sum(counters[f"navdata_{f.name}"] for f in fields(NavdataCounters))
    assert len(got["navdata"]) == navdata_packets > 15
    # A frame split out as the reader was stopped may have no header: close, not equal.
    assert counters["pave_frames"] - 2 <= len(got["video"]) <= counters["pave_frames"]
    assert len(got["video"]) > 10
    for name, messages in got.items():
        stamps = [t for t, _ in messages]
        assert stamps == sorted(stamps), name
        assert start_ns <= stamps[0] and stamps[-1] <= end_ns, name
    # Each AT datagram is whole commands, the keep-alive's REF among them; navdata starts
    # with the drone's header; the video, one PaVE header per frame, numbered in order.
    for _, data in got["at"]:
        assert data.startswith(b"AT*") and data.endswith(b"\r"), data
    assert any(b"AT*REF=" in data for _, data in got["at"])
    assert any(b"AT*CONFIG=" in data for _, data in got["at"])
    decoder = NavdataDecoder()
    assert all(decoder.decode(data) is not None for _, data in got["navdata"][:20])
    numbers = [json.loads(data)["frame_number"] for _, data in got["video"]]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
