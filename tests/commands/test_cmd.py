"""`groundstation cmd` against a real bus in this process (the CLI runs in a thread)."""

from __future__ import annotations

import asyncio
import json

import pytest

from groundstation import cli
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.types import OperatorAbort, OperatorGoal, OperatorKill
from tests.bus.zenoh_fixtures import bus_params
from tests.support.ports import free_tcp_port


@pytest.mark.realtime
async def test_cmd_signs_sends_and_prints_the_reply(capsys: pytest.CaptureFixture[str]) -> None:
    port = free_tcp_port()
    endpoint = ["--connect", f"tcp/127.0.0.1:{port}"]
    async with ZenohBus(bus_params(port)) as bus:
        inbox = bus.serve_commands("drone1")
        codes = [await asyncio.to_thread(cli.main, ["cmd", *argv, *endpoint]) for argv in (
            ["goal", "1.5", "2"], ["abort"], ["kill", "--confirm"], ["land", "--vehicle", "d2"])]
        commands = [inbox.poll() for _ in range(4)]
    out, err = capsys.readouterr()
    replies = [json.loads(line) for line in out.splitlines()]
    assert codes == [0, 0, 0, 2]  # no ground station serves d2: no reply
    assert [r["command"] for r in replies] == ["goal", "abort", "kill"]
    assert all(r["accepted"] for r in replies)
    assert "no reply on groundstation/d2/cmd/land" in err
    goal, abort, kill, nothing = commands
    assert isinstance(goal, OperatorGoal) and (goal.x_m, goal.y_m) == (1.5, 2.0)
    assert isinstance(abort, OperatorAbort) and isinstance(kill, OperatorKill)
    assert nothing is None


@pytest.mark.parametrize(("argv", "message"), [
    (["kill"], "add --confirm"),
    (["goal", "1"], "goal needs two finite numbers"),
    (["goal", "1", "nan"], "goal needs two finite numbers"),
    (["land", "1", "2"], "land takes no coordinates"),
    (["abort", "--confirm"], "--confirm is for kill only"),
    (["land", "--vehicle", "a/b"], "vehicle name"),
    (["land", "--connect", "nowhere"], "--connect"),
])
def test_bad_arguments_are_one_line_and_exit_2(argv: list[str], message: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["cmd", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
