"""The flight core's picture of the other vehicles: the newest checked `state` of each.

Every `PeerObservation` heard on the bus replaces the older one of its vehicle; each peer
becomes a `MovingObstacle` ("peer:<vehicle>") seen where and when it was heard, moving at the
velocity it published, along its published path when it has one. A peer not heard for
`stale_s` is kept at its last known place, standing still, its uncertainty growing with the
age of that observation (`planning.moving_obstacles.sigma_at`): never dropped. A peer on the
ground (before take-off, landed) is no obstacle at flight height.
"""

from __future__ import annotations

from collections.abc import Sequence

from groundstation.flight.moving import MovingObstacle, PeerObservation

ON_THE_GROUND = frozenset({"checks", "landed"})
STALE_S = 1.0  # a peer not heard this long is held at its last known place


class PeerTracker:
    """The newest observation of each peer, as moving obstacles."""

    def __init__(self, stale_s: float = STALE_S) -> None:
        self.stale_s = stale_s
        self._newest: dict[str, PeerObservation] = {}
        self.rejected = 0  # payloads the bus refused (NaN, impossible pose or speed)

    def update(self, observations: Sequence[PeerObservation]) -> None:
        for seen in observations:
            known = self._newest.get(seen.vehicle)
            if known is None or seen.received_s >= known.received_s:
                self._newest[seen.vehicle] = seen

    @property
    def vehicles(self) -> tuple[str, ...]:
        return tuple(sorted(self._newest))

    def moving(self, now_s: float) -> tuple[MovingObstacle, ...]:
        """Every peer in the air as a moving obstacle, in the order of the names."""
        found = []
        for name in self.vehicles:
            seen = self._newest[name]
            if seen.phase in ON_THE_GROUND:
                continue
            silent = now_s - seen.received_s > self.stale_s
            found.append(MovingObstacle(
                key=f"peer:{name}", x_m=seen.x_m, y_m=seen.y_m,
                vx_mps=0.0 if silent else seen.vx_mps, vy_mps=0.0 if silent else seen.vy_mps,
                radius_m=seen.radius_m, sigma_m=seen.sigma_m, seen_s=seen.received_s,
                intent=() if silent else seen.path))
        return tuple(found)


def peer_name(key: str) -> str | None:
    """The vehicle of a "peer:<vehicle>" key; None for a range track."""
    return key.removeprefix("peer:") if key.startswith("peer:") else None
