"""What every link counts, under one name and one meaning; each adapter adds its own.

`LinkCounters` holds the counters every `DroneLink` adapter keeps; `MavlinkLinkCounters` and
`ArdroneLinkCounters` extend it with what only that protocol has. `as_dict` is the flat
snapshot the `counters` property merges with the codecs' and mailboxes' counts.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

from groundstation.mailbox import Mailbox


@dataclass(slots=True)
class LinkCounters:
    commands_sent: int = 0  # send_command calls that reached the wire
    tx_socket_errors: int = 0
    link_lost: int = 0
    link_restored: int = 0
    telemetry_samples: int = 0
    range_sweeps: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def overwritten_counters(*streams: Mailbox[Any]) -> dict[str, int]:
    """`{name}_overwritten` per stream mailbox: values replaced before any reader took them."""
    return {f"{box.name}_overwritten": box.dropped for box in streams}
