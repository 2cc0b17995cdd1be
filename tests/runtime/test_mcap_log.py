"""flight.mcap: the flight log's records as Foxglove's well-known messages, read back with
the `mcap` reader (channels, schemas, counts, time order), a .tlog's MAVLink frames on their
own channel, an AR.Drone link's raw traffic on channels of its own, and a write that fails
ending the MCAP side only (R15)."""

from __future__ import annotations

import dataclasses
import json
import socket
import struct
from collections import defaultdict
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import common as mavlink2

from groundstation.errors import InputError
from groundstation.link.ardrone.pave import PaveHeader
from groundstation.localization.fix import Fix
from groundstation.localization.settings import LocalizationConfig
from groundstation.planning.params import PlannerParams
from groundstation.runtime.camera_feed import CameraFeed
from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.mcap_log import (
    ARDRONE_TOPICS,
    LINK_TOPIC,
    RECORDS_TOPIC,
    TOPICS,
    FlightMcap,
    MirroredLogWriter,
    read_mcap_records,
)
from groundstation.runtime.records import LOG_SCHEMA, scenario_snapshot
from groundstation.scenario import load_scenario
from groundstation.types import CameraFrame
from tests.support.paths import CONFIGS

UNIX_START_S = 1_800_000_000.0
TICKS = 30


def flight_records() -> list[dict[str, Any]]:
    """A short flight's records, of every kind FlightMcap draws; the truth comes last, as
    `fly` writes it after the flight."""
    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    timing = {"compute_ms": 1.0, "latency_ms": None, "overrun": False}
    records: list[dict[str, Any]] = [
        {"kind": "header", "t_s": 0.0, "unix_time_s": UNIX_START_S,
         "scenario": scenario_snapshot(scenario),
         "planner": dataclasses.asdict(PlannerParams())},
        {"kind": "path", "t_s": 0.0, "revision": 1, "reason": "initial",
         "waypoints": [[0.5, 0.5], [2.0, 1.0], [3.0, 3.0]], "goal": [3.0, 3.0],
         "plan_ms": 2.0}]
    for k in range(TICKS):
        t_s = k / 15
        records.append({"kind": "tick", "t_s": t_s, "phase": "follow", "timing": timing,
                        "telemetry": {"altitude_m": 1.2},
                        "estimate": None if k == 0 else {"x_m": 0.5 + 0.05 * k, "y_m": 0.5,
                                                         "yaw_rad": 0.1},
                        "follower": {"path_error_m": 0.01}})
        if k == 10:
            records.append({"kind": "obstacles", "t_s": t_s, "revision": 2, "sensed": [
                {"x_m": 1.5, "y_m": 1.5, "width_m": 0.3, "depth_m": 0.3}]})
            records.append({"kind": "event", "t_s": t_s, "event": "replan",
                            "message": "an obstacle on the path", "details": {}})
    records.append({"kind": "end", "t_s": TICKS / 15, "outcome": "reached", "reached": True,
                    "replans": 1, "takeoff_t_s": 0.0, "landed_t_s": 2.0})
    records += [{"kind": "truth", "t_s": k / 10, "x_m": 0.5, "y_m": 0.5, "z_m": 1.0,
                 "yaw_rad": 0.0} for k in range(5)]
    return records


def write_flight(folder: Path) -> list[dict[str, Any]]:
    with MirroredLogWriter(folder / "flight.jsonl", folder / "flight.mcap") as writer:
        for record in flight_records():
            writer.append(record, now_s=record["t_s"])
    return list(read_flight_log(folder / "flight.jsonl"))


def test_every_record_becomes_foxglove_messages_in_time_order(tmp_path: Path) -> None:
    logged = write_flight(tmp_path)
    with (tmp_path / "flight.mcap").open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        schemas = {c.topic: summary.schemas[c.schema_id].name
                   for c in summary.channels.values()}
        times: dict[str, list[int]] = defaultdict(list)
        for _, channel, message in reader.iter_messages(log_time_order=False):
            times[channel.topic].append(message.log_time)
    assert schemas == {
        TOPICS["scene"]: "foxglove.SceneUpdate", TOPICS["pose"]: "foxglove.PoseInFrame",
        TOPICS["tf"]: "foxglove.FrameTransform", TOPICS["truth"]: "foxglove.PoseInFrame",
        TOPICS["events"]: "foxglove.Log", RECORDS_TOPIC: LOG_SCHEMA}
    counts = {topic: len(stamps) for topic, stamps in times.items()}
    assert counts == {TOPICS["scene"]: 3,  # the room, the path, the sensed obstacle
                      TOPICS["pose"]: TICKS - 1, TOPICS["tf"]: TICKS - 1,  # no estimate at 0
                      TOPICS["truth"]: 5, TOPICS["events"]: 1, RECORDS_TOPIC: len(logged)}
    for topic, stamps in times.items():
        if topic != RECORDS_TOPIC:  # the records keep the log's order: the truth comes last
            assert stamps == sorted(stamps), topic
    start_ns = int(UNIX_START_S * 1e9)
    assert times[TOPICS["scene"]][0] == start_ns
    assert times[TOPICS["pose"]][-1] == start_ns + round((TICKS - 1) / 15 * 1e9)
    # The records, as the flight log has them, for `groundstation replay flight.mcap`.
    assert read_mcap_records(tmp_path / "flight.mcap") == logged


def test_camera_shots_are_compressed_images_at_a_bounded_rate(tmp_path: Path) -> None:
    """Frames at 15 Hz for 4 s through the runtime's feed at 2 Hz: 8 JPEGs on `/camera`,
    each with its tiles' outlines on `/camera/tiles`, at their capture times."""
    config = LocalizationConfig()
    mcap = FlightMcap(tmp_path / "flight.mcap")
    feed = CameraFeed(config.camera, config.pattern, 2.0, record=mcap.add_camera)
    mcap.add(flight_records()[0], b"{}")  # the header: the file's start time
    rng = np.random.default_rng(1)
    above_a_tile = Fix(x_m=1.0, y_m=1.0, yaw_rad=0.3, altitude_m=1.0, quality=0.9,
                       tiles_read=((2, 2), (1, 2), (2, 1)))
    for k in range(4 * 15):
        image = rng.integers(0, 256, (240, 320), dtype=np.uint8)
        shot = feed.shoot(CameraFrame(image, k / 15, k / 15, k), above_a_tile, None)
        if shot is not None and feed.record is not None:
            feed.record(shot.capture_time_s, shot)
    mcap.close()
    with (tmp_path / "flight.mcap").open("rb") as stream:
        messages = [(schema.name if schema else "", channel.topic, message)
                    for schema, channel, message in make_reader(stream).iter_messages()]
    images = [m for name, topic, m in messages if topic == TOPICS["camera"]
              and name == "foxglove.CompressedImage"]
    outlines = [m for name, topic, m in messages if topic == TOPICS["tiles"]
                and name == "foxglove.ImageAnnotations"]
    assert len(images) == len(outlines) == 8  # 2 Hz x 4 s
    stamps = [m.log_time for m in images]
    start_ns = int(UNIX_START_S * 1e9)
    assert stamps == sorted(stamps) and stamps[0] == start_ns
    assert [round((t - start_ns) / 1e9, 3) for t in stamps] == [0.0, 0.533, 1.0, 1.533, 2.0,
                                                                2.533, 3.0, 3.533]
    for message in images:  # the JPEG inside the protobuf message, whole
        data = bytes(message.data)
        jpeg = data[data.index(b"\xff\xd8\xff"):data.rindex(b"\xff\xd9") + 2]
        assert cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_UNCHANGED).shape == (
            240, 320)


def test_a_tlog_s_mavlink_frames_get_a_channel_of_their_own(tmp_path: Path) -> None:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
                                   0, 0, mavlink2.MAV_STATE_ACTIVE).pack(mav),
              mav.attitude_encode(1000, 0.1, 0.0, 0.5, 0.0, 0.0, 0.0).pack(mav)]
    tlog = tmp_path / "flight.tlog"
    tlog.write_bytes(b"".join(struct.pack(">Q", int((UNIX_START_S + n) * 1e6)) + bytes(f)
                              for n, f in enumerate(frames)))
    mcap = FlightMcap(tmp_path / "flight.mcap")
    assert mcap.add_tlog(tlog) == 2
    mcap.close()
    with (tmp_path / "flight.mcap").open("rb") as stream:
        got = [(channel.topic, channel.message_encoding, message.data, message.log_time)
               for _, channel, message in make_reader(stream).iter_messages()]
    assert got == [(LINK_TOPIC, "mavlink", bytes(f), int((UNIX_START_S + n) * 1e9))
                   for n, f in enumerate(frames)]


def test_a_failed_mcap_write_is_one_event_and_the_flight_log_goes_on(tmp_path: Path) -> None:
    writer = MirroredLogWriter(tmp_path / "flight.jsonl", Path("/dev/full"))
    records = flight_records()
    for n, record in enumerate(records):
        writer.append(record, now_s=n * 0.2)  # past the flush interval every time
    writer.close()
    assert writer.mcap.failure is not None and "/dev/full" in writer.mcap.failure
    logged = list(read_flight_log(tmp_path / "flight.jsonl"))
    told = [r for r in logged if r["kind"] == "event" and "flight.mcap" in r["message"]]
    assert len(told) == 1 and told[0]["event"] == "failsafe"
    assert len(logged) == len(records) + 1 and writer.failure is None


def test_an_ardrone_link_s_traffic_gets_channels_of_its_own(tmp_path: Path) -> None:
    header = PaveHeader(payload_size=900, frame_number=7, timestamp_ms=1234, encoded_width=320,
                        encoded_height=240, display_width=320, display_height=240)
    sent = [("navdata", struct.pack("<II", 0x55667788, 0x800) + bytes(8), 2),
            ("at", b"AT*REF=1,290717696\rAT*PCMD=2,0,0,0,0,0\r", 1),
            ("video", json.dumps(dataclasses.asdict(header)).encode(), 3),
            ("at", b"AT*REF=3,290717696\r", 4)]
    mcap = FlightMcap(tmp_path / "flight.mcap")
    for name, data, n in sent:
        mcap.record_link(name, data, int((UNIX_START_S + n) * 1e9))
    mcap.close()
    assert mcap.failure is None
    with (tmp_path / "flight.mcap").open("rb") as stream:
        got = [(channel.topic, channel.message_encoding, schema.name if schema else None,
                message.data, message.log_time)
               for schema, channel, message in make_reader(stream).iter_messages()]
    assert got == [(ARDRONE_TOPICS[s][0], ARDRONE_TOPICS[s][1], ARDRONE_TOPICS[s][2].name, data,
                    int((UNIX_START_S + n) * 1e9))
                   for s, data, n in sorted(sent, key=lambda m: m[2])]
    assert json.loads(got[2][3])["frame_number"] == 7


def test_a_traffic_write_that_fails_is_told_at_the_next_record(tmp_path: Path) -> None:
    writer = MirroredLogWriter(tmp_path / "flight.jsonl", Path("/dev/full"))
    writer.mcap.record_link("at", b"AT*REF=1,290717696\r", int(UNIX_START_S * 1e9))
    assert writer.mcap.failure is not None  # the disk is full: the file ends, quietly
    writer.mcap.record_link("at", b"AT*REF=2,290717696\r", int(UNIX_START_S * 1e9))
    records = flight_records()
    for n, record in enumerate(records):
        writer.append(record, now_s=n * 0.2)
    writer.close()
    logged = list(read_flight_log(tmp_path / "flight.jsonl"))
    told = [r for r in logged if r["kind"] == "event" and "flight.mcap" in r["message"]]
    assert len(told) == 1 and told[0]["event"] == "failsafe" and told[0]["t_s"] == 0.0
    assert len(logged) == len(records) + 1 and writer.failure is None


def test_an_mcap_or_server_that_cannot_be_opened_or_read_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot write the MCAP file"):
        FlightMcap(tmp_path / "missing" / "deeper" / "flight.mcap")
    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        with pytest.raises(InputError, match=f"--foxglove 127.0.0.1:{port}: cannot serve"):
            FlightMcap(tmp_path / "flight.mcap", live=("127.0.0.1", port))
    assert not (tmp_path / "flight.mcap").exists()  # nothing flew: no file left behind
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(InputError, match="not a readable MCAP flight log"):
        read_mcap_records(tmp_path / "junk.mcap")
