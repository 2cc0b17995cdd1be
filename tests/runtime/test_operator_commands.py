"""Operator commands through the runtime's `Bus` port, in lockstep: an in-memory bus with the
zenoh bus's own command queue, so the goal check, the queue and the runtime's handling are
the product's. (The same over real zenoh sessions: tests/flight/test_realtime.py.)"""

from __future__ import annotations

import asyncio
import json
import threading
import time
from pathlib import Path

import pytest
import zenoh

from groundstation.bus.zenoh_bus import CommandQueue, ZenohBus
from groundstation.ports import GoalCheck, JsonObject
from groundstation.runtime.flight_loop import TickView
from groundstation.runtime.memory_bus import MemoryBus as InProcessBus
from groundstation.types import OperatorAbort, OperatorGoal
from sim_bridge.inprocess_link import LockstepEmulator
from tests.bus.zenoh_fixtures import Collector, bus_params, other_session, signed
from tests.runtime.lockstep import fly_lockstep
from tests.support.ports import free_tcp_port


class MemoryBus(InProcessBus):
    """The in-process `Bus` (runtime/memory_bus.py), keeping what is published and serving
    one command queue that the test asks as the zenoh bus's queryables would."""

    def __init__(self) -> None:
        super().__init__(time.monotonic)
        self.published: list[tuple[str, JsonObject]] = []
        self.queue: CommandQueue | None = None
        self.check: GoalCheck | None = None

    def publish(self, key: str, payload: JsonObject) -> None:
        self.published.append((key, payload))
        super().publish(key, payload)

    def serve_commands(self, vehicle: str, check_goal: GoalCheck | None = None) -> CommandQueue:
        self.queue, self.check = super().serve_commands(vehicle, check_goal), check_goal
        return self.queue

    def ask(self, command: OperatorGoal | OperatorAbort) -> str | None:
        """What the zenoh bus does with a query: the goal check, then the queue."""
        assert self.queue is not None and self.check is not None
        if isinstance(command, OperatorGoal) and (reason := self.check(command)) is not None:
            return reason
        return self.queue.offer(command)

    def on(self, topic: str) -> list[JsonObject]:
        return [p for k, p in self.published if k == f"groundstation/drone1/{topic}"]


async def test_goals_are_checked_then_flown_and_an_abort_holds_then_lands(
        tmp_path: Path) -> None:
    """An abort is "stop moving now": hold, then land (it used to stop the motors)."""
    bus = MemoryBus()
    answers: dict[str, str | None] = {}

    def operator(view: TickView, emu: LockstepEmulator) -> None:
        del emu
        if view.phase == "follow" and "outside" not in answers:
            answers["outside"] = bus.ask(OperatorGoal("drone1", 9.0, 1.0, "far"))
            answers["goal"] = bus.ask(OperatorGoal("drone1", 1.2, 3.0, "op-1"))
        if view.phase == "hover" and "abort" not in answers:
            answers["abort"] = bus.ask(OperatorAbort("drone1", "op-2"))

    flown = await fly_lockstep(tmp_path, bus=bus, on_tick=operator)
    assert "outside the room" in (answers["outside"] or "")
    assert answers["goal"] is None and answers["abort"] is None
    estimate = next(t["estimate"] for t in flown.ticks() if t["phase"] == "hover")
    assert abs(estimate["x_m"] - 1.2) < 0.05 and abs(estimate["y_m"] - 3.0) < 0.05
    assert flown.mission.outcome == "aborted" and flown.mission.reached
    assert flown.emulator.sim.phase.value == "landed" and not flown.emulator.sim.crashed
    phases = [t["phase"] for t in flown.ticks()]
    assert "abort" in phases and phases.index("landing") > phases.index("abort")
    # Every tick published its state; paths and events went out as they happened.
    states = bus.on("state")
    assert len(states) == len(flown.ticks())
    figures = states[-1]["tick"]
    assert states[-1]["phase"] == "landed"
    assert isinstance(figures, dict) and figures["count"] == len(states)
    paths = bus.on("path")
    assert [p["revision"] for p in paths] == list(range(1, len(paths) + 1))
    assert paths[-1]["reason"] == "goal" and paths[-1]["goal"] == {"x_m": 1.2, "y_m": 3.0}
    commands = [e["message"] for e in bus.on("events") if e["kind"] == "command"]
    assert commands == ["new goal (1.2, 3)", "abort"]
    assert bus.on("obstacles")


@pytest.mark.realtime  # a whole lockstep flight over a real bus: about 10 s
async def test_a_stranger_on_the_bus_cannot_drop_the_drone(tmp_path: Path) -> None:
    """Finding 1, R13: a plain zenoh client's `cmd/abort` mid-flight stopped the motors at
    1.2 m. Over a real bus, strangers' aborts and kills (unsigned, another key, a replayed
    signed one) are all refused and reported, and the flight reaches its goal."""
    port = free_tcp_port()
    answers: list[dict[str, object]] = []
    finished = threading.Semaphore(0)
    sent = 0

    def on_reply(reply: zenoh.Reply) -> None:
        if reply.ok is not None:
            answers.append(json.loads(reply.ok.payload.to_bytes()))

    def stranger(view: TickView, emu: LockstepEmulator) -> None:
        nonlocal sent
        del emu
        if view.phase != "follow" or sent >= 30:
            return
        kill = {"schema": "groundstation.cmd.kill/1", "confirm": "kill"}
        kind, payload = [("abort", None), ("kill", json.dumps(kill).encode()),
                         ("abort", signed("drone1", "abort", {}, key=b"x" * 32))][sent % 3]
        sent += 1
        session.get(f"groundstation/drone1/cmd/{kind}",
                    zenoh.handlers.Callback(on_reply, finished.release), payload=payload)

    events = Collector()
    async with ZenohBus(bus_params(port)) as bus:
        session = await asyncio.to_thread(other_session, port)
        try:
            subscriber = session.declare_subscriber("groundstation/drone1/events", events)
            flown = await fly_lockstep(tmp_path, bus=bus, on_tick=stranger)
            for _ in range(sent):
                assert await asyncio.to_thread(finished.acquire, True, 5.0)
            await asyncio.sleep(1.2)  # the last second's refusals reach their event
            subscriber.undeclare()  # type: ignore[no-untyped-call]
        finally:
            session.close()  # type: ignore[no-untyped-call]
    assert sent == 30 and len(answers) == 30 and not any(a["accepted"] for a in answers)
    assert flown.mission.outcome == "reached" and not flown.emulator.sim.crashed
    assert bus.counters["commands_unauthenticated"] == 30
    assert any("refused" in e["message"] for _, e in events.samples if e["kind"] == "command")
