"""What happened during a flight: `FlightEvent` and its kinds, plain values.

The flight core emits them; the runtime writes them to the flight log (`event` records) and
publishes them on the bus (`groundstation/<vehicle>/events`, whose `kind` is `EventKind`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

EventKind = Literal["phase", "replan", "failsafe", "command", "link", "handover",
                    "model_mismatch", "excitation", "peer"]


@dataclass(frozen=True, slots=True)
class FlightEvent:
    """Something that happened: a phase change, a re-plan, a failsafe, a command, the link,
    the plant parting from its model, an identification experiment's axis, another vehicle
    (a rejected payload, a hold or a re-plan for it)."""

    time_s: float  # since the flight started
    kind: EventKind
    message: str
    details: Mapping[str, object] = field(default_factory=dict)
