"""`groundstation fly --fast` writes a .tlog too: the lockstep link's traffic as the MAVLink
frames the emulated vehicle and the ground station would exchange, stamped with the virtual
clock, read back by pymavlink's `mavutil` and by `mavlogdump.py` (the tool MAVProxy's users
run); and the flight log's header keeps the floor's tile pattern for `replay --view`."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from groundstation.cli import main
from groundstation.errors import InputError
from groundstation.link.loopback import LinkRequest
from groundstation.link.tlog import TlogWriter
from groundstation.localization.pattern import FloorPattern
from groundstation.runtime.flight_log import read_flight_log
from groundstation.runtime.records import floor_from_header
from groundstation.scenario import load_scenario
from groundstation.types import Command
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import CommandVerdict, SimDrone
from sim_bridge.lockstep_tlog import LockstepTlog
from tests.support.paths import CONFIGS

MAVLOGDUMP = Path(sys.executable).with_name("mavlogdump.py")
GCS = (255, mavlink.MAV_COMP_ID_MISSIONPLANNER)
VEHICLE = (1, 1)


@dataclass
class Frame:
    type: str
    stamp_s: float
    source: tuple[int, int]
    fields: dict[str, Any]


@dataclass
class Flight:
    out: Path
    records: list[dict[str, Any]]
    frames: list[Frame]

    @property
    def header(self) -> dict[str, Any]:
        return self.records[0]

    def of(self, kind: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["kind"] == kind]

    def frames_of(self, type_: str) -> list[Frame]:
        return [f for f in self.frames if f.type == type_]


def read_tlog(path: Path) -> list[Frame]:
    """Every message of a .tlog as pymavlink's `mavutil` reads it (BAD_DATA included)."""
    log = mavutil.mavlink_connection(str(path))
    frames = []
    while (message := log.recv_match()) is not None:
        frames.append(Frame(message.get_type(), message._timestamp,
                            (message.get_srcSystem(), message.get_srcComponent()),
                            message.to_dict()))
    log.close()
    return frames


def fly_fast(out: Path, *argv: str) -> list[dict[str, Any]]:
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["fly", "--fast", "--no-zenoh", "--json", "--out", str(out), *argv]) == 0
    return list(read_flight_log(out / "flight.jsonl"))


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Flight:
    out = tmp_path_factory.mktemp("fast") / "flight"
    records = fly_fast(out)
    return Flight(out, records, read_tlog(out / "flight.tlog"))


@pytest.mark.realtime
def test_the_header_points_at_the_tlog_and_the_end_counts_its_frames(flown: Flight) -> None:
    assert flown.header["mode"] == "lockstep"
    assert flown.header["tlog"] == str(flown.out / "flight.tlog")
    counters = flown.of("end")[0]["link_counters"]
    assert counters["tlog_frames"] == len(flown.frames) > 2000
    assert counters["tlog_frames_lost"] == 0
    assert not flown.frames_of("BAD_DATA")


@pytest.mark.realtime
def test_the_stamps_are_the_virtual_clock(flown: Flight) -> None:
    stamps = [f.stamp_s for f in flown.frames]
    assert stamps == sorted(stamps)
    # ATTITUDE carries the vehicle's own time: the stamps keep its pace exactly, not the
    # wall clock's (the flight took a few wall seconds).
    attitude = flown.frames_of("ATTITUDE")
    epoch_s = attitude[0].stamp_s - attitude[0].fields["time_boot_ms"] / 1000
    for frame in attitude:
        assert frame.stamp_s - epoch_s == pytest.approx(frame.fields["time_boot_ms"] / 1000,
                                                        abs=2e-3)
    flight_time_s = flown.records[-1]["flight_time_s"]
    # (the last frame may fall on the last tick: the span can equal the flight time; the
    # stamps are whole microseconds, each cut down, read back as floats near 1.8e9 s, so
    # such a span may come out a microsecond short, and a float's step more)
    assert flight_time_s - 2e-6 <= stamps[-1] - stamps[0] < flight_time_s + 10.0
    assert abs(stamps[0] - flown.header["unix_time_s"]) < 60.0  # a Unix time, as MAVProxy's


@pytest.mark.realtime
def test_the_vehicle_s_frames_are_the_samples_the_ground_station_got(flown: Flight) -> None:
    counts = Counter(f.type for f in flown.frames if f.source == VEHICLE)
    assert counts["ATTITUDE"] == counts["OPTICAL_FLOW"] > 900  # 30 Hz for 30 s and more
    assert counts["OBSTACLE_DISTANCE"] > 300 and counts["HEARTBEAT"] >= 30
    sent = {(f.fields["roll"], f.fields["pitch"], f.fields["yaw"])
            for f in flown.frames_of("ATTITUDE")}
    heights = {f.fields["ground_distance"] for f in flown.frames_of("OPTICAL_FLOW")}
    received = [t["telemetry"] for t in flown.of("tick") if t["telemetry"] is not None]
    for sample in received:  # MAVLink's floats are 32-bit; yaw is clockwise (NED)
        assert tuple(float(np.float32(v)) for v in (sample["roll_rad"], sample["pitch_rad"],
                                                    -sample["yaw_rad"])) in sent
        assert float(np.float32(sample["altitude_m"])) in heights
    modes = {f.fields["base_mode"] & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
             for f in flown.frames_of("HEARTBEAT") if f.source == VEHICLE}
    assert modes == {0, mavlink.MAV_MODE_FLAG_SAFETY_ARMED}  # landed, flying, landed


@pytest.mark.realtime
def test_the_ground_station_s_frames_are_its_commands_and_requests(flown: Flight) -> None:
    manual = flown.frames_of("MANUAL_CONTROL")
    assert {f.source for f in manual} == {GCS}
    commands = [t["command"] for t in flown.of("tick") if t["command"] is not None]
    assert [(f.fields["x"], f.fields["y"], f.fields["z"], f.fields["r"]) for f in manual] == [
        (round(1000 * fwd), round(-1000 * left), round(1000 * up), round(-1000 * yaw))
        for fwd, left, up, yaw in commands]
    asked = [f.fields["command"] for f in flown.frames_of("COMMAND_LONG")]
    assert asked == [mavlink.MAV_CMD_COMPONENT_ARM_DISARM, mavlink.MAV_CMD_NAV_TAKEOFF,
                     mavlink.MAV_CMD_NAV_LAND]
    acks = flown.frames_of("COMMAND_ACK")
    assert [a.fields["command"] for a in acks] == asked
    assert {a.fields["result"] for a in acks} == {mavlink.MAV_RESULT_ACCEPTED}
    assert {a.source for a in acks} == {VEHICLE}


@pytest.mark.realtime
def test_mavlogdump_prints_the_flight(flown: Flight) -> None:
    tlog = str(flown.out / "flight.tlog")
    attitude = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "ATTITUDE", tlog],
                              capture_output=True, text=True, timeout=120, check=True)
    lines = attitude.stdout.splitlines()
    assert len(lines) == len(flown.frames_of("ATTITUDE"))
    assert all("ATTITUDE {time_boot_ms" in line for line in lines)
    csv = subprocess.run([sys.executable, str(MAVLOGDUMP), "--types", "OPTICAL_FLOW",
                          "--format", "csv", tlog],
                         capture_output=True, text=True, timeout=120, check=True)
    rows = csv.stdout.splitlines()
    assert "ground_distance" in rows[0] and len(rows) == len(flown.frames_of("OPTICAL_FLOW")) + 1


@pytest.mark.realtime
def test_recording_leaves_the_flight_unchanged(flown: Flight, tmp_path: Path) -> None:
    config = tmp_path / "no-tlog.toml"
    config.write_text("[runtime.log]\ntlog = false\n")
    records = fly_fast(tmp_path / "flight", "--config", str(config))
    assert records[0]["tlog"] is None and not (tmp_path / "flight" / "flight.tlog").exists()

    def flown_path(recs: list[dict[str, Any]]) -> list[Any]:
        return [(r["t_s"], r["estimate"], r["command"]) for r in recs if r["kind"] == "tick"]

    assert flown_path(records) == flown_path(flown.records)


@pytest.mark.realtime
def test_the_header_keeps_the_floor(flown: Flight) -> None:
    assert flown.header["floor"] == dataclasses.asdict(FloorPattern())
    assert floor_from_header(flown.header, "flight.jsonl") == FloorPattern()


def test_a_header_s_floor_reads_back_or_says_why_not() -> None:
    floor = FloorPattern(tiles_x=5, tiles_y=6, spacing_m=0.6)
    assert floor_from_header({"floor": dataclasses.asdict(floor)}, "f.jsonl") == floor
    assert floor_from_header({}, "f.jsonl") is None  # a log from before the floor was kept
    with pytest.raises(InputError, match=r"f\.jsonl: the header's floor is not usable"):
        floor_from_header({"floor": {"tiles_x": 0}}, "f.jsonl")


def test_the_recorder_writes_what_mavutil_reads(tmp_path: Path) -> None:
    """Without a flight: each kind of traffic, at virtual times, in the file."""
    scenario = load_scenario(CONFIGS / "fig14_room.toml")
    sim = SimDrone(scenario, sim_config_from_scenario(scenario))
    tlog = LockstepTlog(TlogWriter(tmp_path / "t.tlog"), sim)
    takeoff = LinkRequest("takeoff", 1)
    tlog.heartbeats(0.0)  # the ground station has not spoken: the vehicle's heartbeat only
    tlog.telemetry(0.5, sim.measure_attitude(), sim.measure_flow())
    tlog.request(1.0, takeoff)
    tlog.request(1.5, takeoff)  # resent: counted in `confirmation`
    tlog.answer(1.5, takeoff, CommandVerdict.ACCEPTED)
    tlog.command(2.0, Command(forward=0.5, left=-0.25, up=0.0, yaw_ccw=0.1))
    tlog.heartbeats(3.0)
    scan = sim.scan_range()
    assert scan is not None
    tlog.ranges(3.5, scan)
    tlog.close()
    frames = read_tlog(tmp_path / "t.tlog")
    assert [f.type for f in frames] == [
        "HEARTBEAT", "ATTITUDE", "OPTICAL_FLOW", "COMMAND_LONG", "COMMAND_LONG",
        "COMMAND_LONG", "COMMAND_LONG", "COMMAND_ACK", "COMMAND_ACK", "MANUAL_CONTROL",
        "HEARTBEAT", "HEARTBEAT", "OBSTACLE_DISTANCE"]
    offsets = [round(f.stamp_s - frames[0].stamp_s, 3) for f in frames]
    assert offsets == [0.0, 0.5, 0.5, 1.0, 1.0, 1.5, 1.5, 1.5, 1.5, 2.0, 3.0, 3.0, 3.5]
    assert [f.fields["confirmation"] for f in frames if f.type == "COMMAND_LONG"] == [0, 0, 1, 1]
    assert [f.source for f in frames if f.type == "HEARTBEAT"] == [VEHICLE, VEHICLE, GCS]
    manual = next(f.fields for f in frames if f.type == "MANUAL_CONTROL")
    assert (manual["x"], manual["y"], manual["r"], manual["target"]) == (500, 250, -100, 1)
