"""The zenoh bus over real sessions on 127.0.0.1 (multicast scouting off)."""

from __future__ import annotations

import asyncio
import json
import math
import tomllib

import pytest

from groundstation.bus import schema
from groundstation.bus.settings import BusParams
from groundstation.bus.zenoh_bus import ZenohBus, zenoh_config
from groundstation.config import build
from groundstation.errors import ConfigError
from groundstation.types import OperatorAbort, OperatorGoal, OperatorLand
from tests.bus.test_schema import GOAL, report
from tests.bus.zenoh_fixtures import Collector, bus_params, other_session, query, signed
from tests.support.ports import free_tcp_port


async def eventually(condition: object, timeout_s: float = 3.0) -> None:
    async with asyncio.timeout(timeout_s):
        while not (callable(condition) and condition()):
            await asyncio.sleep(0.01)


def test_the_default_config_listens_on_loopback_with_scouting_off() -> None:
    config = zenoh_config(BusParams())
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert json.loads(config.get_json("mode")) == "peer"


def test_bad_endpoints_are_refused() -> None:
    with pytest.raises(ValueError, match="not a zenoh endpoint"):
        BusParams(listen=("127.0.0.1:7447",))


async def test_another_session_receives_the_state() -> None:
    port = free_tcp_port()
    async with ZenohBus(bus_params(port)) as bus:
        session = await asyncio.to_thread(other_session, port)
        try:
            got = Collector()
            subscriber = session.declare_subscriber(schema.ALL_STATES, got)
            key = schema.topic_key("drone1", "state")
            await asyncio.sleep(0.3)  # the subscription reaches the bus
            for i in range(15):
                bus.publish(key, schema.state_payload(report(time_s=float(i))))
                await asyncio.sleep(1 / 15)
            await eventually(lambda: got.count() >= 14)
            subscriber.undeclare()  # type: ignore[no-untyped-call]
        finally:
            session.close()  # type: ignore[no-untyped-call]
    keys = {k for k, _ in got.samples}
    assert keys == {"groundstation/drone1/state"}
    assert all(p["schema"] == "groundstation.state/1" for _, p in got.samples)
    times = [p["time_s"] for _, p in got.samples]
    assert times == sorted(times)
    assert bus.counters["published"] == 15


async def test_commands_are_queued_and_answered() -> None:
    port = free_tcp_port()
    async with ZenohBus(bus_params(port)) as bus:
        inbox = bus.serve_commands("drone1")
        session = await asyncio.to_thread(other_session, port)
        try:
            await asyncio.sleep(0.3)
            replies = await query(session, "groundstation/drone1/cmd/goal",
                                  signed("drone1", "goal", json.loads(GOAL)))
            assert replies == [{"schema": "groundstation.cmd_reply/1", "vehicle": "drone1",
                                "command": "goal", "accepted": True, "reason": "",
                                "request_id": "r1"}]
            assert inbox.poll() == OperatorGoal("drone1", 3.0, 2.5, "r1")
            assert inbox.poll() is None
            [land] = await query(session, "groundstation/drone1/cmd/land",
                                 signed("drone1", "land", {}))
            assert land["accepted"]
            assert await asyncio.wait_for(inbox.get(), 1.0) == OperatorLand("drone1")
        finally:
            session.close()  # type: ignore[no-untyped-call]


async def test_malformed_and_refused_commands_get_their_reason() -> None:
    port = free_tcp_port()

    def inside_room(goal: OperatorGoal) -> str | None:
        return None if 0 <= goal.x_m <= 4 else f"goal x {goal.x_m} m is outside the room [0, 4]"

    async with ZenohBus(bus_params(port)) as bus:
        inbox = bus.serve_commands("drone1", check_goal=inside_room)
        session = await asyncio.to_thread(other_session, port)
        try:
            await asyncio.sleep(0.3)
            far = signed("drone1", "goal", {"schema": "groundstation.cmd.goal/1", "x_m": 9,
                                            "y_m": 1})
            half = signed("drone1", "goal", {"schema": "groundstation.cmd.goal/1", "x_m": 1})
            for payload, reason in [(far, "outside the room"), (b"{nope", "not JSON"),
                                    (half, "missing field 'y_m'")]:
                [reply] = await query(session, "groundstation/drone1/cmd/goal", payload)
                assert reply["accepted"] is False and reason in reply["reason"]
            assert inbox.poll() is None
            assert bus.counters["commands_rejected"] == 3
            assert bus.counters["commands_accepted"] == 0
        finally:
            session.close()  # type: ignore[no-untyped-call]


async def test_a_full_queue_refuses_goals_but_never_a_stop() -> None:
    port = free_tcp_port()
    async with ZenohBus(bus_params(port, command_queue_size=2)) as bus:
        inbox = bus.serve_commands("drone1")
        session = await asyncio.to_thread(other_session, port)
        try:
            await asyncio.sleep(0.3)
            key = "groundstation/drone1/cmd/"
            goal = json.loads(GOAL)
            for _ in range(2):
                [ok] = await query(session, key + "goal", signed("drone1", "goal", goal))
                assert ok["accepted"]
            [busy] = await query(session, key + "goal", signed("drone1", "goal", goal))
            assert not busy["accepted"] and "busy" in busy["reason"]
            [stop] = await query(session, key + "abort", signed("drone1", "abort", {}))
            assert stop["accepted"]
        finally:
            session.close()  # type: ignore[no-untyped-call]
    assert [type(inbox.poll()) for _ in range(3)] == [OperatorGoal, OperatorAbort, type(None)]
    assert bus.counters["commands_evicted"] == 1


async def test_a_session_in_the_same_process_goes_through_the_queryable() -> None:
    """This process holds both sessions: the command still crosses the queryable and its
    validation (nothing short-cuts to the runtime's queue)."""
    port = free_tcp_port()
    async with ZenohBus(bus_params(port)) as bus:
        inbox = bus.serve_commands("drone1")
        session = await asyncio.to_thread(other_session, port)
        try:
            await asyncio.sleep(0.3)
            [reply] = await query(session, "groundstation/drone1/cmd/abort", b"[]")
            assert not reply["accepted"] and "JSON object" in reply["reason"]
            [reply] = await query(session, "groundstation/drone1/cmd/abort",
                                  signed("drone1", "abort", {}))
            assert reply["accepted"]
        finally:
            session.close()  # type: ignore[no-untyped-call]
        assert inbox.poll() == OperatorAbort("drone1") and inbox.poll() is None


async def test_publishing_never_blocks_drops_the_oldest_and_counts() -> None:
    port = free_tcp_port()
    async with ZenohBus(bus_params(port, outbox_size=2)) as bus:
        for i in range(5):  # no await: the publishing task cannot run meanwhile
            bus.publish("groundstation/d/events", {"schema": "groundstation.event/1", "i": i})
        bus.publish("groundstation/d/events", {"x": math.nan})
        assert bus.counters["publish_dropped"] == 3
        assert bus.counters["publish_bad_payload"] == 1
        await eventually(lambda: bus.counters["published"] == 2)


async def test_a_busy_listen_port_is_a_config_error() -> None:
    port = free_tcp_port()
    async with ZenohBus(bus_params(port)):
        with pytest.raises(ConfigError, match=f"listen tcp/127.0.0.1:{port}"):
            async with ZenohBus(bus_params(port)):
                pass


def test_bus_params_come_from_a_toml_table() -> None:
    table = tomllib.loads('[bus]\nlisten = ["tcp/127.0.0.1:7450"]\nmode = "client"\n')["bus"]
    params = build(BusParams, table, source="gs.toml", where="bus")
    assert params == BusParams(listen=("tcp/127.0.0.1:7450",), mode="client")
    with pytest.raises(ConfigError, match=r"gs.toml: \[bus\] listen: 'nowhere' is not a zenoh"):
        build(BusParams, {"listen": ["nowhere"]}, source="gs.toml", where="bus")
