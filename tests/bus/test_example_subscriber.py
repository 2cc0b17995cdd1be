"""examples/subscribe_state.py runs as documented against a live bus."""

from __future__ import annotations

import asyncio
import signal
import sys

from groundstation.types import OperatorGoal
from tests.commands.test_watch import publishing
from tests.support.paths import REPO_ROOT
from tests.support.ports import free_tcp_port


async def test_the_example_prints_state_and_sends_a_goal() -> None:
    port = free_tcp_port()
    async with publishing(port, vehicles=("drone1",)) as bus:
        inbox = bus.serve_commands("drone1")
        process = await asyncio.create_subprocess_exec(
            sys.executable, str(REPO_ROOT / "examples" / "subscribe_state.py"), "--connect",
            f"tcp/127.0.0.1:{port}", "--vehicle", "drone1", "--goal", "3.0", "2.5",
            stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
        assert process.stdout is not None
        try:
            async with asyncio.timeout(10.0):
                first = (await process.stdout.readline()).decode()
                state = (await process.stdout.readline()).decode()
            process.send_signal(signal.SIGINT)
            async with asyncio.timeout(10.0):
                await process.communicate()
        finally:
            if process.returncode is None:
                process.kill()
                await process.wait()
    assert first.strip() == "goal (3.0, 2.5) accepted"
    assert state.startswith("drone1 t=") and "follow" in state and "x=1.0 y=2.0" in state
    assert process.returncode == 0
    assert inbox.poll() == OperatorGoal("drone1", 3.0, 2.5, "example")
