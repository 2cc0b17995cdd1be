"""Who the ground station listens to: a spoofed vehicle heartbeat from another address never
receives a command (issue 11, finding 3), and a signed link reads only signed frames (R8)."""

from __future__ import annotations

import asyncio
import os
import time
from pathlib import Path

import pytest

from groundstation.errors import InputError
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.signing import load_key, ticks
from groundstation.types import Command
from tests.link.mavlink.peer import MavlinkPeer
from tests.link.mavlink.test_adapter import eventually, listen_link
from tests.support.ports import free_udp_port

FORWARD = Command(forward=0.5, left=0.0, up=0.0, yaw_ccw=0.0)


def key_file(folder: Path, secret: bytes = bytes(range(32)), mode: int = 0o600) -> Path:
    path = folder / "mavlink.key"
    path.write_bytes(secret)
    os.chmod(path, mode)
    return path


async def fly_sticks(link: MavlinkUdpLink, count: int) -> None:
    for _ in range(count):
        link.send_command(FORWARD)
        await asyncio.sleep(0.01)


async def test_a_spoofed_vehicle_heartbeat_never_receives_a_command() -> None:
    port = free_udp_port()
    async with (MavlinkPeer(gcs_addr=("127.0.0.1", port)) as vehicle,
                listen_link(port) as link):
        # System 1 again, from another port, heartbeats at 100 Hz (the spoofer).
        async with MavlinkPeer(gcs_addr=("127.0.0.1", port), heartbeat_period_s=0.01) as spoofer:
            await eventually(lambda: link.counters["rx_other_address"] > 20)
            await fly_sticks(link, 45)
            await asyncio.sleep(0.1)
        assert spoofer.received.manual_controls == []
        assert spoofer.received.heartbeats == [] and spoofer.received.command_longs == []
        assert len(vehicle.received.manual_controls) == 45
        assert link.connected and link.counters["vehicle_moved"] == 0


async def test_after_link_loss_the_vehicle_is_taken_at_its_new_address(
        caplog: pytest.LogCaptureFixture) -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as vehicle, listen_link(port) as link:
        vehicle.silent = True
        await eventually(lambda: not link.connected)
        async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as moved:
            await eventually(lambda: link.connected)
            await fly_sticks(link, 5)
            await eventually(lambda: len(moved.received.manual_controls) == 5)
        assert link.counters["vehicle_moved"] == 1
    assert "after link loss" in caplog.text


def test_a_key_readable_by_others_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="readable by others"):
        load_key(key_file(tmp_path, mode=0o644))
    with pytest.raises(InputError, match="31 bytes, expected 32"):
        load_key(key_file(tmp_path, bytes(31)))
    with pytest.raises(InputError, match="No such file"):
        load_key(tmp_path / "absent.key")
    with pytest.raises(InputError, match="readable by others"):
        MavlinkUdpLink.from_uri(f"mavlink+udp://127.0.0.1:14550?signing_key="
                                f"{key_file(tmp_path, mode=0o640)}")


async def test_a_signed_link_reads_only_frames_signed_with_its_key(tmp_path: Path) -> None:
    path = key_file(tmp_path)
    port = free_udp_port()
    now = ticks(time.time())
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as vehicle:
        vehicle.sign_with(load_key(path).secret, now)
        link = listen_link(port, signing_key=str(path))
        async with link:
            async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as unsigned:
                unsigned.sign_with(bytes(32), now)  # a wrong key
                await eventually(lambda: link.counters["rx_bad_sig"] > 10)
            await fly_sticks(link, 5)
            await eventually(lambda: len(vehicle.received.manual_controls) == 5)
            assert link.counters["rx_other_address"] == 0  # the impostor was never read
        sent = link.counters["tx_frames"]
    # The next session's first timestamp comes after every one this session used.
    assert int((tmp_path / "mavlink.key.timestamp").read_text()) >= now + sent
