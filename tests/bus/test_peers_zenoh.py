"""Two ground stations' buses hear each other over real zenoh sessions on 127.0.0.1
(scouting off, explicit tcp endpoints): `ZenohBus.peers`."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

from groundstation.bus import schema
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.flight.moving import PeerObservation
from groundstation.ports import PeerInbox
from tests.bus.test_peers import ROOM, path, state
from tests.bus.zenoh_fixtures import bus_params, other_session
from tests.support.ports import free_tcp_port


class Heard:
    """Everything an inbox gave over the polls so far."""

    def __init__(self, inbox: PeerInbox) -> None:
        self.inbox = inbox
        self.seen: list[PeerObservation] = []
        self.rejected: list[str] = []

    def poll(self, now_s: float = 0.0) -> None:
        seen, rejected = self.inbox.poll(now_s)
        self.seen += seen
        self.rejected += rejected

    async def until(self, condition: object, timeout_s: float = 3.0) -> None:
        async with asyncio.timeout(timeout_s):
            while True:
                self.poll()
                if callable(condition) and condition():
                    return
                await asyncio.sleep(0.02)


@contextlib.asynccontextmanager
async def two_buses() -> AsyncIterator[tuple[ZenohBus, ZenohBus, int]]:
    """Bus `a` listens; bus `b` listens on its own port and connects to `a`'s."""
    port_a, port_b = free_tcp_port(), free_tcp_port()
    async with (ZenohBus(bus_params(port_a)) as a,
                ZenohBus(bus_params(port_b, connect=(f"tcp/127.0.0.1:{port_a}",))) as b):
        yield a, b, port_a


async def publish_until(bus: ZenohBus, payloads: dict[str, dict[str, object]],
                        heard: Heard, condition: object) -> None:
    """Publish `payloads` (by key) every 50 ms until `condition`: the subscription takes a
    moment to reach the other session."""
    async with asyncio.timeout(5.0):
        while not (callable(condition) and condition()):
            for key, payload in payloads.items():
                bus.publish(key, payload)
            await asyncio.sleep(0.05)
            heard.poll()


async def hearing_b(a: ZenohBus, b: ZenohBus) -> tuple[Heard, str]:
    """a hearing b, once a has heard b's state at (0.5, 1.0) m, b's time 1 s; b's state key."""
    heard = Heard(a.peers("a", ROOM))
    key = schema.topic_key("b", "state")
    await publish_until(b, {key: state("b", time_s=1.0, x_m=0.5)}, heard, lambda: heard.seen)
    return heard, key


async def test_two_buses_hear_each_others_state_and_path_but_not_their_own() -> None:
    async with two_buses() as (a, b, _):
        heard_by_a, heard_by_b = Heard(a.peers("a", ROOM)), Heard(b.peers("b", ROOM))
        await publish_until(b, {schema.topic_key("b", "path"): path(),
                                schema.topic_key("b", "state"): state("b", x_m=2.5, y_m=1.05)},
                            heard_by_a, lambda: heard_by_a.seen and heard_by_a.seen[-1].path)
        await publish_until(a, {schema.topic_key("a", "state"): state("a", x_m=1.0, y_m=3.0)},
                            heard_by_b, lambda: heard_by_b.seen)
    assert {o.vehicle for o in heard_by_a.seen} == {"b"}
    assert {o.vehicle for o in heard_by_b.seen} == {"a"}
    assert heard_by_a.seen[-1].path == ((2.0, 1.0), (1.0, 2.0))
    assert (heard_by_b.seen[-1].x_m, heard_by_b.seen[-1].y_m) == (1.0, 3.0)
    assert heard_by_a.rejected == heard_by_b.rejected == []


async def test_nan_and_a_teleport_are_rejected_with_the_peer_and_the_field() -> None:
    async with two_buses() as (a, b, _):
        heard, key = await hearing_b(a, b)
        b.publish(key, state("b", time_s=1.07, x_m=3.0))  # 2.5 m in 70 ms
        nan = state("b", time_s=1.1, x_m=0.5)
        nan["pose"] = {"x_m": None, "y_m": 1.0}  # how a NaN estimate goes on the bus
        b.publish(key, nan)
        await heard.until(lambda: len(heard.rejected) >= 2)
    assert heard.rejected == [
        "peer 'b' state: pose jumped 2.50 m in 0.07 s from (0.50, 1.00) (at most 0.63 m at "
        "3 m/s)",
        "peer 'b' state: pose.x_m is null: a finite number needed"]


async def test_a_raw_nan_token_from_another_program_is_rejected() -> None:
    async with two_buses() as (a, _, port_a):
        heard = Heard(a.peers("a", ROOM))
        session = await asyncio.to_thread(other_session, port_a)
        try:
            publisher = session.declare_publisher("groundstation/intruder/state")
            async with asyncio.timeout(5.0):
                while not heard.rejected:
                    publisher.put(b'{"schema": "groundstation.state/1", "pose": {"x_m": NaN}}')
                    await asyncio.sleep(0.05)
                    heard.poll()
        finally:
            session.close()  # type: ignore[no-untyped-call]
    assert heard.rejected[0] == ("peer 'intruder' state: payload is not JSON: NaN is not "
                                 "allowed")
    assert heard.seen == []


async def test_a_silent_peer_gives_nothing_new_and_is_not_forgotten() -> None:
    async with two_buses() as (a, b, _):
        heard, key = await hearing_b(a, b)
        await asyncio.sleep(0.3)  # what was under way arrives
        heard.poll()
        count = len(heard.seen)
        for _ in range(5):  # b falls silent: no news, no rejection, no "lost" message
            await asyncio.sleep(0.1)
            heard.poll()
        assert len(heard.seen) == count and heard.rejected == []
        # The reference is kept: a teleport after the silence is still measured against it.
        b.publish(key, state("b", time_s=1.1, x_m=3.0))
        await heard.until(lambda: heard.rejected)
    assert "pose jumped 2.50 m in 0.10 s from (0.50, 1.00)" in heard.rejected[0]
