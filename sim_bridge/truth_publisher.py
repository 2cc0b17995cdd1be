"""Ground truth on zenoh: `sim/<vehicle>/truth` while flying, `sim/<vehicle>/score` at the end.

Payloads are JSON objects with a `schema` field (`sim_bridge.truth/1`, `sim_bridge.score/1`).
The session is opened in peer mode with multicast scouting off and explicit endpoints only
(`listen` and/or `connect`, such as tcp/127.0.0.1:7448), so nothing leaves loopback unless
asked to.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import zenoh

from sim_bridge.drone import SimDrone

TRUTH_SCHEMA = "sim_bridge.truth/1"


def open_session(listen: Sequence[str], connect: Sequence[str]) -> zenoh.Session:
    """A peer session on exactly these endpoints, multicast scouting off."""
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return zenoh.open(config)


def truth_key(vehicle: str) -> str:
    return f"sim/{vehicle}/truth"


def score_key(vehicle: str) -> str:
    return f"sim/{vehicle}/score"


class TruthPublisher:
    """Publishes the drone's truth at `publish_rate_hz`; a `Scheduled` adapter for the runner."""

    def __init__(self, sim: SimDrone, session: zenoh.Session) -> None:
        self.sim = sim
        self._session = session
        vehicle = sim.config.vehicle
        self._truth = session.declare_publisher(truth_key(vehicle))
        self._score = session.declare_publisher(score_key(vehicle))
        self._period_s = 1.0 / sim.config.truth.publish_rate_hz
        self._next_k = math.ceil(sim.time_s / self._period_s - 1e-9)
        self.published = 0

    def next_due_s(self) -> float:
        return self._next_k * self._period_s

    def pump(self, t_s: float) -> None:
        self._next_k = max(self._next_k + 1, math.floor(t_s / self._period_s + 1e-9) + 1)
        sample: dict[str, Any] = {
            "schema": TRUTH_SCHEMA,
            "vehicle": self.sim.config.vehicle,
            **self.sim.truth_sample(),
        }
        self._truth.put(json.dumps(sample))
        self.published += 1

    def publish_score(self, score: dict[str, Any]) -> None:
        self._score.put(json.dumps(score))

    def close(self) -> None:
        self._truth.undeclare()  # type: ignore[no-untyped-call]
        self._score.undeclare()  # type: ignore[no-untyped-call]
