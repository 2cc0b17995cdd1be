"""Who may command, and what every command query gets back (findings 1, 9 and the bus half
of 8; R13, R14, R16), over real zenoh sessions on 127.0.0.1 with scouting off."""

from __future__ import annotations

import asyncio
import json
import sys
import time
from pathlib import Path

import pytest

from groundstation.bus import credential
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.errors import ConfigError
from groundstation.types import OperatorAbort, OperatorKill
from tests.bus.test_schema import GOAL
from tests.bus.zenoh_fixtures import Collector, bus_params, query, serving, signed
from tests.support.paths import REPO_ROOT
from tests.support.ports import free_tcp_port

CMD = "groundstation/drone1/cmd/"
ABORT = {"schema": "groundstation.cmd.abort/1", "request_id": "a1"}


async def test_only_a_fresh_command_signed_with_the_operator_key_is_accepted() -> None:
    """Finding 1: a plain zenoh client's `cmd/abort` was accepted. Now anything but a fresh,
    signed command is refused with the reason, counted, and raises an event within 2 s."""
    async with serving() as (bus, inbox, session):
        events = Collector()
        subscriber = session.declare_subscriber("groundstation/drone1/events", events)
        sent_s = time.monotonic()
        [plain] = await query(session, CMD + "abort", None)
        refused: list[tuple[bytes | None, str]] = [
            (json.dumps(ABORT).encode(), "no operator credential"),
            (signed("drone1", "abort", ABORT, key=b"k" * 32), "does not match"),
            (signed("drone1", "abort", ABORT, unix_time_s=time.time() - 120), "stale"),
            (signed("drone2", "abort", ABORT), "does not match"),  # another key expr
        ]
        replies = [plain] + [(await query(session, CMD + "abort", p))[0] for p, _ in refused]
        good = signed("drone1", "abort", ABORT)
        [accepted] = await query(session, CMD + "abort", good)
        [replayed] = await query(session, CMD + "abort", good)
        async with asyncio.timeout(2.0):
            while not events.count():
                await asyncio.sleep(0.01)
        alarm_s = time.monotonic() - sent_s
        subscriber.undeclare()  # type: ignore[no-untyped-call]
    assert "no operator credential" in plain["reason"]
    for reply, (_, reason) in zip(replies[1:], refused, strict=True):
        assert reply["accepted"] is False and reason in reply["reason"], reply
    assert accepted["accepted"] and accepted["request_id"] == "a1"
    assert not replayed["accepted"] and "replayed" in replayed["reason"]
    assert inbox.poll() == OperatorAbort("drone1", "a1") and inbox.poll() is None
    assert bus.counters["commands_unauthenticated"] == 6
    assert bus.counters["commands_rejected"] == 6 and bus.counters["commands_accepted"] == 1
    _, event = events.samples[0]
    assert event["kind"] == "command" and "refused" in event["message"] and alarm_s < 2.0


async def test_a_key_file_others_can_read_stops_the_bus_with_a_clear_error(
        tmp_path: Path) -> None:
    path = tmp_path / "operator.key"
    credential.load_or_create_key(path)
    path.chmod(0o640)
    with pytest.raises(ConfigError, match="readable by others"):
        async with ZenohBus(bus_params(free_tcp_port(), operator_key_file=str(path))):
            pass


async def test_without_the_key_requirement_unsigned_commands_pass() -> None:
    """`require_operator_key = false` is for a bus behind zenoh's own access control."""
    async with serving(require_operator_key=False) as (_, inbox, session):
        [reply] = await query(session, CMD + "land", None)
    assert reply["accepted"] and inbox.poll() is not None


async def test_a_kill_needs_its_confirmation() -> None:
    """R14: stopping the motors is `cmd/kill` with `"confirm": "kill"`, never an abort."""
    async with serving() as (_, inbox, session):
        kill = {"schema": "groundstation.cmd.kill/1", "request_id": "k"}
        [bare] = await query(session, CMD + "kill", signed("drone1", "kill", kill))
        [wrong] = await query(session, CMD + "kill",
                              signed("drone1", "kill", {**kill, "confirm": "yes"}))
        [confirmed] = await query(session, CMD + "kill",
                                  signed("drone1", "kill", {**kill, "confirm": "kill"}))
    assert not bare["accepted"] and '"confirm": "kill"' in bare["reason"]
    assert not wrong["accepted"]
    assert confirmed["accepted"]
    assert inbox.poll() == OperatorKill("drone1", "k") and inbox.poll() is None


async def test_a_deeply_nested_payload_gets_a_refusal_not_a_recursion_error() -> None:
    """Finding 9: 4,000 bytes of `[` got no reply (a RecursionError in the loop)."""
    async with serving() as (bus, _, session):
        replies = {name: await query(session, CMD + "goal", payload) for name, payload in [
            ("brackets", b"[" * 4000), ("objects", b'{"a":' * 800),
            ("large", b" " * 5000), ("binary", bytes(range(256)) * 4)]}
    for name, reason in [("brackets", "nests deeper"), ("objects", "nests deeper"),
                         ("large", "at most 4096"), ("binary", "not UTF-8")]:
        [reply] = replies[name]
        assert not reply["accepted"] and reason in reply["reason"], name
    assert bus.counters["commands_rejected"] == 4


async def test_signed_commands_beyond_the_rate_are_answered_rate_limited() -> None:
    async with serving(command_rate_hz=5.0, command_burst=3, command_queue_size=50) as (
            bus, _, session):
        goal = json.loads(GOAL)
        replies = [(await query(session, CMD + "goal", signed("drone1", "goal", goal)))[0]
                   for _ in range(10)]
    limited = [r for r in replies if "rate limited" in r["reason"]]
    assert 4 <= len(limited) <= 7 and sum(r["accepted"] for r in replies) == 10 - len(limited)
    assert bus.counters["commands_rate_limited"] == len(limited)


@pytest.mark.realtime
async def test_a_flood_of_commands_is_answered_in_full() -> None:
    """Finding 8 (bus half), R16: 1,000 valid and 1,000 invalid commands a second from
    another process; every query is answered and at most the rate is accepted, while the
    event loop keeps taking commands at the tick's 15 Hz. (How late the loop wakes under the
    flood is a timing figure: `bench/bench_command_flood.py` measures it.)"""
    seconds, per_second = 3.0, 1000
    port = free_tcp_port()
    async with ZenohBus(bus_params(port)) as bus:
        inbox = bus.serve_commands("drone1")
        sender = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "tests.bus.command_flood", "--port", str(port),
            "--seconds", str(seconds), "--per-second", str(per_second), cwd=REPO_ROOT,
            stdout=asyncio.subprocess.PIPE)
        waiting = asyncio.ensure_future(sender.communicate())
        taken = 0
        while not waiting.done():
            await asyncio.sleep(1 / 15)
            while inbox.poll() is not None:
                taken += 1
        out, _ = await waiting
    flood = json.loads(out)
    counters, outcomes = bus.counters, flood["outcomes"]
    print(f"R16 bus: {flood['sent']} queries in {flood['duration_s']:.2f} s, "
          f"{sum(outcomes.values())} answered {outcomes}")
    assert flood["sent"] == 2 * seconds * per_second == flood["finished"]
    assert sum(outcomes.values()) == flood["sent"]  # one reply to every query
    assert counters["commands_accepted"] + counters["commands_rejected"] + counters[
        "commands_rate_limited"] == flood["sent"]
    assert counters["commands_unauthenticated"] == flood["sent"] // 4
    # 20 a second with a burst of 5 (the bucket's clock runs a little past the sender's).
    assert 0 < outcomes["accepted"] <= 20 * (flood["duration_s"] + 1) + 5
    assert taken == outcomes["accepted"]
