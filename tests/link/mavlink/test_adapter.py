"""The MAVLink/UDP adapter against a pymavlink vehicle peer over real sockets."""

from __future__ import annotations

import asyncio
import math
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from groundstation.config import build
from groundstation.errors import (
    CommandDeniedError,
    ConfigError,
    InputError,
    LinkError,
    LinkTimeoutError,
)
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import MavlinkEndpoint, MavlinkParams, parse_uri
from groundstation.types import Command
from tests.link.drivers import TEST_MAVLINK_PARAMS
from tests.link.mavlink.peer import MavlinkPeer
from tests.link.mjpeg_server import MjpegServer, jpeg, sample_image
from tests.support.ports import free_udp_port


async def eventually(condition: object, timeout_s: float = 2.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not (callable(condition) and condition()):
            await asyncio.sleep(0.01)


def listen_link(port: int, **changes: object) -> MavlinkUdpLink:
    params = replace(TEST_MAVLINK_PARAMS, **changes)  # type: ignore[arg-type]
    return MavlinkUdpLink(MavlinkEndpoint("listen", "127.0.0.1", port), params)


# ---- URIs -------------------------------------------------------------------------------


def test_uri_forms() -> None:
    endpoint, params = parse_uri("mavlink+udp://127.0.0.1:14550")
    assert endpoint == MavlinkEndpoint("listen", "127.0.0.1", 14550)
    assert params.gcs_sysid == 255
    endpoint, params = parse_uri("mavlink+udp://127.0.0.1:14551?mode=connect&gcs_sysid=250"
                                 "&link_loss_s=3.0&video_uri=http://127.0.0.1:8080/cam")
    assert endpoint == MavlinkEndpoint("connect", "127.0.0.1", 14551)
    assert (params.gcs_sysid, params.link_loss_s) == (250, 3.0)
    assert params.video_uri == "http://127.0.0.1:8080/cam"
    assert parse_uri("mavlink+udp://127.0.0.1")[0].port == 14550


@pytest.mark.parametrize(("uri", "error", "message"), [
    ("udp://127.0.0.1:14550", InputError, "not a mavlink"),
    ("mavlink+udp://127.0.0.1:99999", InputError, "port"),
    ("mavlink+udp://127.0.0.1:14550?mode=broadcast", InputError, "listen or connect"),
    ("mavlink+udp://127.0.0.1:14550?gcs_sysid=0", ConfigError, "gcs_sysid"),
    ("mavlink+udp://127.0.0.1:14550?link_loss_s=soon", ConfigError, "link_loss_s"),
    ("mavlink+udp://127.0.0.1:14550?colour=red", ConfigError, "unknown key 'colour'"),
    ("mavlink+udp://127.0.0.1:14550?z_mode=up", ConfigError, "z_mode"),
])
def test_bad_uris_name_the_problem(uri: str, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=message):
        parse_uri(uri)


@pytest.mark.parametrize(("query", "message"), [
    ("gcs_sysid=2.5", "gcs_sysid: expected an integer, got '2.5'"),
    ("link_loss_s=soon", "link_loss_s: expected a number, got 'soon'"),
    ("mjpeg=fast", r"unknown key 'mjpeg' \(known: .*gcs_sysid.*mode.*z_mode"),
    ("heartbeat_period_s=", "heartbeat_period_s: expected a number, got ''"),
])
def test_the_shared_query_parser_refuses_unknown_keys_and_bad_values(query: str,
                                                                     message: str) -> None:
    uri = f"mavlink+udp://127.0.0.1:14550?{query}"
    with pytest.raises(ConfigError, match=message) as refused:
        parse_uri(uri)
    assert str(refused.value).startswith(f"{uri}: [link URI]")  # names the URI


# ---- connecting ---------------------------------------------------------------------------


async def test_connect_mode_sends_to_a_listening_vehicle() -> None:
    async with MavlinkPeer() as peer:  # no GCS address: it waits to be talked to
        link = MavlinkUdpLink(MavlinkEndpoint("connect", "127.0.0.1", peer.port),
                              TEST_MAVLINK_PARAMS)
        async with link:
            assert link.connected
            gcs = peer.received.heartbeats[0]
            assert (gcs.type, gcs.autopilot) == (mavlink.MAV_TYPE_GCS,
                                                 mavlink.MAV_AUTOPILOT_INVALID)
            assert gcs.get_srcSystem() == 255


async def test_connect_timeout_to_a_silent_port_names_the_endpoint() -> None:
    port = free_udp_port()
    link = MavlinkUdpLink(MavlinkEndpoint("connect", "127.0.0.1", port),
                          replace(TEST_MAVLINK_PARAMS, connect_timeout_s=0.5))
    start = time.monotonic()
    with pytest.raises(LinkTimeoutError, match=f"sending to udp 127.0.0.1:{port}.*nothing"):
        async with link:
            pass
    assert time.monotonic() - start < 1.0


async def test_a_gcs_heartbeat_is_not_a_vehicle() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port), autopilot=mavlink.MAV_AUTOPILOT_INVALID,
                           sysid=7) as other_gcs:
        other_gcs.send_telemetry = False
        with pytest.raises(LinkTimeoutError, match=r"system\(s\) 7, but no vehicle heartbeat"):
            async with listen_link(port, connect_timeout_s=0.6):
                pass


async def test_the_port_in_use_is_a_clear_error() -> None:
    async with MavlinkPeer() as peer:
        link = MavlinkUdpLink(MavlinkEndpoint("listen", "127.0.0.1", peer.port))
        with pytest.raises(LinkError, match=r"cannot open udp 127\.0\.0\.1"):
            async with link:
                pass


async def test_heartbeats_go_out_at_their_period() -> None:
    port = free_udp_port()
    async with (MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer,
                listen_link(port, heartbeat_period_s=0.1)):
        before = len(peer.received.heartbeats)
        await asyncio.sleep(1.0)
        sent = len(peer.received.heartbeats) - before
    assert 8 <= sent <= 12


async def test_other_systems_are_ignored() -> None:
    port = free_udp_port()
    async with (MavlinkPeer(gcs_addr=("127.0.0.1", port)) as vehicle,
                listen_link(port) as link):
        async with MavlinkPeer(gcs_addr=("127.0.0.1", port), sysid=9) as intruder:
            intruder.state.battery_pct = 5
            await eventually(lambda: link.counters["rx_other_system"] > 20)
        vehicle.send_status_now()
        await asyncio.sleep(0.1)
        sample = await anext(aiter(link.telemetry()))
        assert sample.battery_pct == 80


async def test_message_rates_are_requested_and_flow_slowed_while_positions_come() -> None:
    port = free_udp_port()
    async with (MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer,
                listen_link(port, telemetry_rate_hz=25.0, status_rate_hz=2.0)):
        def flow_intervals_us() -> list[float]:
            return [m.param2 for m in peer.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
                    if int(m.param1) == mavlink.MAVLINK_MSG_ID_OPTICAL_FLOW]

        # Asked for with the rest, then slowed: LOCAL_POSITION_NED gives the velocities.
        await eventually(lambda: len(flow_intervals_us()) == 2)
        assert flow_intervals_us() == [pytest.approx(40_000), pytest.approx(500_000)]
        peer.velocity_message = "optical_flow"  # the vehicle lost its position estimate
        await eventually(lambda: len(flow_intervals_us()) == 3)
        assert flow_intervals_us()[2] == pytest.approx(40_000)
    asked: dict[int, float] = {}
    for m in peer.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL):
        asked.setdefault(int(m.param1), m.param2)  # the first request of each
    assert asked[mavlink.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(40_000)
    assert asked[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(40_000)
    assert asked[mavlink.MAVLINK_MSG_ID_SYS_STATUS] == pytest.approx(500_000)
    assert mavlink.MAVLINK_MSG_ID_OBSTACLE_DISTANCE in asked
    assert mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE in asked


async def test_a_stream_nothing_reads_is_stopped_once_heard() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port):
        def stopped() -> list[int]:
            return [int(m.param1) for m in peer.commands(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
                    if m.param2 == -1]

        unread = mavlink.MAVLink_global_position_int_message(0, 0, 0, 0, 1200, 0, 0, 0, 0)
        async with asyncio.timeout(2.0):  # heard before the rates are set: left until then
            while not stopped():
                peer.send(unread)
                await asyncio.sleep(0.02)
        for _ in range(5):  # the vehicle's next ones cross the request: not asked twice
            peer.send(unread)
            await asyncio.sleep(0.02)
        assert stopped() == [mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT]  # ATTITUDE streams on


async def test_the_advertised_camera_stream_is_used() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer:
        peer.video_uri = "http://127.0.0.1:9/bottom.mjpg"
        async with listen_link(port) as link:
            await eventually(lambda: link.video_uri == peer.video_uri)


async def test_optical_flow_gives_body_velocities_and_height() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer:
        peer.velocity_message = "optical_flow"
        peer.state.yaw_ned_rad = math.radians(90)  # facing east
        peer.state.vn_mps, peer.state.ve_mps = 0.5, 0.2  # north is on the left, east ahead
        peer.state.down_m = -1.1
        async with listen_link(port) as link:
            async with asyncio.timeout(2.0):
                sample = await anext(aiter(link.telemetry()))
    assert sample.vx_body_mps == pytest.approx(0.2, abs=1e-6)
    assert sample.vy_body_mps == pytest.approx(0.5, abs=1e-6)
    assert sample.altitude_m == pytest.approx(1.1, abs=1e-6)


async def test_camera_stamps_on_the_vehicle_clock_become_ours() -> None:
    port = free_udp_port()
    async with (MjpegServer() as camera, MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer):
        peer.video_uri = camera.url
        async with listen_link(port) as link:
            frames = link.frames()
            got = asyncio.ensure_future(anext(aiter(frames)))
            async with asyncio.timeout(3.0):
                while not got.done():
                    camera.push(jpeg(sample_image(5)), stamp_s=peer.vehicle_s() - 0.1)
                    await asyncio.sleep(0.05)
            frame = got.result()
    assert frame.receive_time_s - frame.capture_time_s == pytest.approx(0.1, abs=0.03)
    assert link.counters["img_no_timestamp"] == 0


# ---- commands -----------------------------------------------------------------------------


async def test_command_accepted_first_try() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        await link.arm(timeout=2.0)
        arms = peer.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        assert [m.confirmation for m in arms] == [0]
        assert (arms[0].target_system, arms[0].target_component) == (1, 1)


async def test_command_denied_names_the_result_and_the_vehicle_text() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        peer.policies[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = "deny"
        with pytest.raises(CommandDeniedError,
                           match=r"MAV_CMD_COMPONENT_ARM_DISARM refused by the vehicle: "
                                 r"MAV_RESULT_DENIED.*PreArm: test says no"):
            await link.arm(timeout=2.0)
        peer.policies[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = "accept"
        peer.policies[mavlink.MAV_CMD_NAV_TAKEOFF] = "unsupported"
        with pytest.raises(CommandDeniedError, match="MAV_RESULT_UNSUPPORTED"):
            await link.takeoff(timeout=2.0)


async def test_no_answer_retries_with_confirmation_then_times_out() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        peer.policies[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = "silent"
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError, match=r"no COMMAND_ACK after 3 tries of 0\.25 s"):
            await link.arm(timeout=5.0)
        assert time.monotonic() - start == pytest.approx(0.75, abs=0.2)
        tries = peer.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        assert [m.confirmation for m in tries] == [0, 1, 2]


async def test_the_caller_timeout_bounds_the_retries() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        peer.policies[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = "silent"
        start = time.monotonic()
        with pytest.raises(LinkTimeoutError):
            await link.arm(timeout=0.3)
        assert time.monotonic() - start < 0.5


async def test_in_progress_waits_for_the_final_answer() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        peer.policies[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = "in_progress"  # final after 0.3 s
        start = time.monotonic()
        await link.arm(timeout=3.0)
        assert time.monotonic() - start >= 0.3  # longer than one try (0.25 s): it waited
        assert len(peer.commands(mavlink.MAV_CMD_COMPONENT_ARM_DISARM)) == 1  # no re-send
        assert peer.state.armed


async def test_an_ack_for_another_gcs_does_not_answer_ours() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        peer.policies[mavlink.MAV_CMD_COMPONENT_ARM_DISARM] = "silent"
        task = asyncio.ensure_future(link.arm(timeout=1.0))
        await asyncio.sleep(0.05)
        peer.send(peer._mav.command_ack_encode(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                                               mavlink.MAV_RESULT_ACCEPTED, 0, 0, 42, 0))
        with pytest.raises(LinkTimeoutError):
            await task
        assert link.counters["ack_unsolicited"] >= 1


async def test_manual_control_axes_in_throttle_mode() -> None:
    port = free_udp_port()
    async with (MavlinkPeer(gcs_addr=("127.0.0.1", port),
                            autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) as peer,
                listen_link(port, interface="manual") as link):
        await link.takeoff(timeout=3.0)  # sticks count once in LOITER, after the take-off
        link.send_command(Command(forward=0.2, left=0.4, up=0.0, yaw_ccw=0.5))
        link.send_command(Command(up=-1.0))
        await eventually(lambda: len(peer.received.manual_controls) == 2)
    first, second = peer.received.manual_controls
    assert (first.x, first.y, first.z, first.r, first.target) == (200, -400, 500, -500, 1)
    assert second.z == 0


# ---- the .tlog ----------------------------------------------------------------------------


async def test_the_tlog_holds_both_directions_and_pymavlink_reads_it(tmp_path: Path) -> None:
    port = free_udp_port()
    path = tmp_path / "flight.tlog"
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer:
        link = MavlinkUdpLink(MavlinkEndpoint("listen", "127.0.0.1", port), TEST_MAVLINK_PARAMS,
                              tlog_path=path)
        async with link:
            link.send_command(Command(forward=0.5))
            await link.arm(timeout=2.0)
            peer.send_raw(b"\xfd\x09garbage that is not a frame")
            await asyncio.sleep(0.3)
    reader = mavutil.mavlink_connection(str(path))
    seen: dict[tuple[int, str], int] = {}
    stamps = []
    try:
        while (msg := reader.recv_match()) is not None:
            key = (msg.get_srcSystem(), msg.get_type())
            seen[key] = seen.get(key, 0) + 1
            stamps.append(msg._timestamp)
    finally:
        reader.close()
    assert seen[(255, "HEARTBEAT")] >= 1 and seen[(255, "MANUAL_CONTROL")] == 1
    assert seen[(255, "COMMAND_LONG")] >= 1
    assert seen[(1, "HEARTBEAT")] >= 1 and seen[(1, "ATTITUDE")] >= 5
    assert seen[(1, "COMMAND_ACK")] >= 1
    assert ("BAD_DATA" not in {k for _, k in seen})
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 30


# ---- OBSTACLE_DISTANCE frames ---------------------------------------------------------------


async def test_a_north_aligned_sweep_is_turned_into_the_body_frame() -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        peer.state.yaw_ned_rad = math.radians(90)  # facing east; room yaw -90 degrees
        await asyncio.sleep(0.1)
        ranges = link.ranges()
        distances = [65535] * 72
        distances[18] = 150  # 90 degrees clockwise from north: east, dead ahead
        distances[0] = 120  # north: on the drone's left
        peer.send_obstacles(distances, increment_deg=5.0, frame=mavlink.MAV_FRAME_LOCAL_NED)
        async with asyncio.timeout(2.0):
            sweep = await anext(aiter(ranges))
    got = dict(zip(sweep.distances_m, sweep.bearings_rad, strict=True))
    assert got[1.5] == pytest.approx(0.0, abs=1e-6)
    assert got[1.2] == pytest.approx(math.pi / 2, abs=1e-6)
    assert sweep.clear_bearings_rad == ()


async def test_a_sweep_is_stamped_when_the_vehicle_measured_it() -> None:
    """A loaded ground station reads datagrams late: a sweep stamped on the vehicle's clock
    keeps that instant (mapped through the telemetry's stamps); an unstamped one (time_usec
    0, or from another component's clock) is stamped on arrival."""
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        await asyncio.sleep(0.3)  # the vehicle's clock is learnt from its ATTITUDE stamps
        ranges = link.ranges()
        loop = asyncio.get_running_loop()
        sent_s = loop.time()
        peer.send_obstacles([150], increment_deg=5.0,
                            time_usec=round((peer.vehicle_s() - 0.4) * 1e6))
        peer.send_obstacles([150], increment_deg=5.0)
        async with asyncio.timeout(2.0):
            stamped = await anext(aiter(ranges))
            unstamped = await anext(aiter(ranges))
        received_s = loop.time()
    assert sent_s - 0.4 - 0.01 <= stamped.time_s <= sent_s - 0.4 + 0.02
    assert sent_s <= unstamped.time_s <= received_s


def test_link_params_come_from_a_toml_table() -> None:
    table = tomllib.loads("[link.mavlink]\nlink_loss_s = 5.0\nz_mode = \"throttle\"\n"
                          "[link.mavlink.mjpeg]\nread_timeout_s = 1.0\n")["link"]["mavlink"]
    params = build(MavlinkParams, table, source="gs.toml", where="link.mavlink")
    assert (params.link_loss_s, params.z_mode, params.mjpeg.read_timeout_s) == (5.0, "throttle",
                                                                                 1.0)
    with pytest.raises(ConfigError, match=r"link_loss_s: must be longer than heartbeat"):
        build(MavlinkParams, {"link_loss_s": 0.5}, source="gs.toml", where="link.mavlink")
