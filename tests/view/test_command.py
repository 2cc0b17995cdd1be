"""`groundstation view` and `fly --view` as a user runs them: real processes, a real bus."""

from __future__ import annotations

import asyncio
import subprocess
import sys
import urllib.request

import pytest

from tests.bus.zenoh_fixtures import serving
from tests.support.ports import free_tcp_port


def _groundstation(*argv: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "groundstation", *argv], capture_output=True,
                          text=True, timeout=timeout_s, check=False)


@pytest.mark.realtime
async def test_view_says_its_address_serves_the_page_and_stops_when_told() -> None:
    port = free_tcp_port()
    async with serving() as (bus, _inbox, _session):
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "groundstation", "view", "--port", str(port), "--connect",
            bus.params.listen[0], "--duration-s", "3", stderr=asyncio.subprocess.PIPE)
        assert proc.stderr is not None
        first = (await asyncio.wait_for(proc.stderr.readline(), 20.0)).decode()
        assert first.startswith(f"view: http://127.0.0.1:{port}/"), first
        page = await asyncio.to_thread(
            lambda: urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5).read())
        assert b"view.js" in page
        rest = (await asyncio.wait_for(proc.stderr.read(), 20.0)).decode()
        assert await proc.wait() == 0, rest
        assert "bus messages forwarded" in rest


@pytest.mark.realtime
def test_view_without_a_ground_station_is_one_line_and_status_2() -> None:
    done = _groundstation("view", "--port", "0", "--connect",
                          f"tcp/127.0.0.1:{free_tcp_port()}")
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "cannot reach a ground station" in done.stderr


def test_fly_view_needs_the_bus() -> None:
    done = _groundstation("fly", "--fast", "--view", "--no-zenoh")
    assert done.returncode == 2 and "drop --no-zenoh" in done.stderr
