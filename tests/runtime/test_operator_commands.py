"""Operator commands through the runtime's `Bus` port, in lockstep: an in-memory bus with the
zenoh bus's own command queue, so the goal check, the queue and the runtime's handling are
the product's. (The same over real zenoh sessions: tests/flight/test_realtime.py.)"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Self

from groundstation.bus.zenoh_bus import BusCounters, CommandQueue
from groundstation.ports import GoalCheck, JsonObject
from groundstation.runtime.flight_loop import TickView
from groundstation.types import OperatorAbort, OperatorGoal
from sim_bridge.inprocess_link import LockstepEmulator
from tests.runtime.lockstep import fly_lockstep


class MemoryBus:
    """The `Bus` port in memory: keeps what is published, serves one command queue."""

    def __init__(self) -> None:
        self.published: list[tuple[str, JsonObject]] = []
        self.queue: CommandQueue | None = None
        self.check: GoalCheck | None = None
        self._counters = BusCounters()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        return None

    def publish(self, key: str, payload: JsonObject) -> None:
        self.published.append((key, payload))

    def serve_commands(self, vehicle: str, check_goal: GoalCheck | None = None) -> CommandQueue:
        self.queue, self.check = CommandQueue(16, self._counters), check_goal
        return self.queue

    def ask(self, command: OperatorGoal | OperatorAbort) -> str | None:
        """What the zenoh bus does with a query: the goal check, then the queue."""
        assert self.queue is not None and self.check is not None
        if isinstance(command, OperatorGoal) and (reason := self.check(command)) is not None:
            return reason
        return self.queue.offer(command)

    @property
    def counters(self) -> Mapping[str, int]:
        return self._counters.as_dict()

    def on(self, topic: str) -> list[JsonObject]:
        return [p for k, p in self.published if k == f"groundstation/drone1/{topic}"]


async def test_goals_are_checked_then_flown_and_an_abort_stops_the_motors(tmp_path: Path) -> None:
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
    assert flown.emulator.sim.phase.value == "landed"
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
