"""`groundstation watch` against a real bus (in-process, and as a process for Ctrl-C)."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
import time
from collections.abc import AsyncIterator

import pytest

from groundstation.bus import schema
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.commands import watch
from groundstation.errors import InputError
from tests.bus.test_schema import report
from tests.bus.zenoh_fixtures import bus_params
from tests.support.ports import free_tcp_port


def watch_args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="groundstation watch")
    watch.add_arguments(parser)
    return parser.parse_args(argv)


@contextlib.asynccontextmanager
async def publishing(port: int, vehicles: tuple[str, ...] = ("drone1", "drone2"),
                     ) -> AsyncIterator[ZenohBus]:
    """A bus on `port` publishing a state for each vehicle at 15 Hz, plus a malformed one."""
    async with ZenohBus(bus_params(port)) as bus:

        async def loop() -> None:
            tick = 0
            while True:
                for name in vehicles:
                    bus.publish(schema.topic_key(name, "state"),
                                schema.state_payload(report(vehicle=name, time_s=tick / 15)))
                bus.publish(schema.topic_key("broken", "state"), {"not": "a state"})
                tick += 1
                await asyncio.sleep(1 / 15)

        task = asyncio.ensure_future(loop())
        try:
            yield bus
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


async def test_json_mode_prints_every_vehicle(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_tcp_port()
    async with publishing(port):
        args = watch_args("--connect", f"tcp/127.0.0.1:{port}", "--json", "--count", "20")
        code = await asyncio.to_thread(watch.run, args)
    out, err = capsys.readouterr()
    states = [json.loads(line) for line in out.splitlines()]
    assert code == 0 and len(states) == 20
    assert {s["vehicle"] for s in states} == {"drone1", "drone2"}
    assert "malformed ignored" in err and "20 state messages" in err


async def test_the_status_lines_name_vehicle_phase_and_pose(
        capsys: pytest.CaptureFixture[str]) -> None:
    port = free_tcp_port()
    async with publishing(port, vehicles=("drone1",)):
        args = watch_args("--connect", f"tcp/127.0.0.1:{port}", "--duration-s", "1.0",
                          "--rate-hz", "4")
        assert await asyncio.to_thread(watch.run, args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert 2 <= len(lines) <= 6
    assert lines[-1].startswith("drone1       follow")
    assert "x   1.00 y   2.00 z  1.20 m" in lines[-1] and "bat 81 %" in lines[-1]


@pytest.mark.realtime  # waits out real timeouts
def test_nothing_to_connect_to_is_a_clear_error() -> None:
    port = free_tcp_port()
    start = time.monotonic()
    with pytest.raises(InputError, match=f"cannot reach a ground station at tcp/127.0.0.1:{port}"):
        watch.run(watch_args("--connect", f"tcp/127.0.0.1:{port}"))
    assert time.monotonic() - start < 5.0


def test_a_malformed_endpoint_is_a_clear_error() -> None:
    with pytest.raises(InputError, match="--connect"):
        watch.run(watch_args("--connect", "127.0.0.1:7447"))


async def test_ctrl_c_ends_it_cleanly() -> None:
    port = free_tcp_port()
    async with publishing(port, vehicles=("drone1",)):
        process = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "groundstation.commands.watch", "--connect",
            f"tcp/127.0.0.1:{port}", "--json", stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE)
        assert process.stdout is not None and process.stderr is not None
        try:
            async with asyncio.timeout(10.0):
                first = json.loads(await process.stdout.readline())
            assert first["vehicle"] == "drone1"
            process.send_signal(signal.SIGINT)
            async with asyncio.timeout(10.0):
                _, err = await process.communicate()
        finally:
            if process.returncode is None:
                process.kill()
                await process.wait()
    assert process.returncode == 0, err.decode()
    assert "state messages from drone1" in err.decode()
    assert "Traceback" not in err.decode()
