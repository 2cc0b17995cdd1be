"""The `Bus` port inside one process, for a fleet flown in lockstep (runtime/fleet_flight.py).

Every vehicle's ground station publishes on it as it would on zenoh, the same payloads; each
one's peers are heard through the bus's own `PeerMailbox` (groundstation/bus/peers.py), the
payloads passed through the same JSON and the same checks as a zenoh sample, stamped on the
lockstep clock. Nothing is dropped or delayed: a state published at one tick is heard by the
others at their next one. Operator commands are served by the zenoh bus's own queue (nobody
sends any in lockstep).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import TracebackType
from typing import Self

from groundstation.bus import schema
from groundstation.bus.peers import PeerMailbox
from groundstation.bus.zenoh_bus import BusCounters, CommandQueue
from groundstation.planning.geometry import RoomLike
from groundstation.ports import GoalCheck, JsonObject

COMMAND_QUEUE = 16


class MemoryBus:
    """What every vehicle publishes, handed to every other vehicle's peer mailbox."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self._clock = clock
        self._mailboxes: list[PeerMailbox] = []
        self._counters = BusCounters()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        return None

    def publish(self, key: str, payload: JsonObject) -> None:
        self._counters.published += 1
        if key.endswith(("/state", "/path")):
            data = schema.to_json(payload)
            for mailbox in self._mailboxes:
                mailbox.offer(key, data)

    def serve_commands(self, vehicle: str, check_goal: GoalCheck | None = None) -> CommandQueue:
        del vehicle, check_goal
        return CommandQueue(COMMAND_QUEUE, self._counters)

    def peers(self, vehicle: str, room: RoomLike) -> PeerMailbox:
        mailbox = PeerMailbox(schema.check_vehicle_name(vehicle), room, self._clock)
        self._mailboxes.append(mailbox)
        return mailbox

    @property
    def counters(self) -> Mapping[str, int]:
        return self._counters.as_dict()
