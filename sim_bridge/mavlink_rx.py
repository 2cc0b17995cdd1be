"""Received datagrams -> MAVLink messages, with every rejection counted.

pymavlink's generated dialect is the codec only. Each datagram is parsed by a fresh parser
in robust mode, so no garbage can leave state behind that wedges the next one; pymavlink then
reports bad bytes as BAD_DATA messages and a frame with an id outside the dialect as
UNKNOWN_<id> instead of raising.

Every datagram lands in exactly one counter, so `accepted + rejected == datagrams` always:

- `accepted`: well formed and at least one frame the vehicle acts on;
- structural problems, which drop the whole datagram: `rx_empty`, `rx_bad_magic` (bytes that
  start no frame), `rx_bad_crc`, `rx_bad_length` (length field disagrees with the frame),
  `rx_bad_flags` (unknown incompatibility flags), `rx_bad_signature`, `rx_malformed` (payload
  that does not unpack), `rx_truncated` (ends inside a frame), `rx_unknown_msgid`;
- problems found by the vehicle in a well-formed frame, counted through `reject`:
  `rx_wrong_target` (addressed to another system), `rx_out_of_range` (a stick beyond
  +-1000);
- `rx_ignored`: well formed, but nothing in it the vehicle handles (PARAM_REQUEST_LIST, ...).

A datagram is counted once, under its first problem.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

STRUCTURAL = (
    "rx_empty",
    "rx_bad_magic",
    "rx_bad_crc",
    "rx_bad_length",
    "rx_bad_flags",
    "rx_bad_signature",
    "rx_malformed",
    "rx_truncated",
    "rx_unknown_msgid",
)
SEMANTIC = ("rx_wrong_target", "rx_out_of_range")
REJECTIONS = (*STRUCTURAL, *SEMANTIC, "rx_ignored")

# pymavlink's BAD_DATA reasons, by the start of their text.
_BAD_DATA_REASONS = (
    ("Bad prefix", "rx_bad_magic"),
    ("invalid MAVLink prefix", "rx_bad_magic"),
    ("invalid MAVLink CRC", "rx_bad_crc"),
    ("invalid MAVLink message length", "rx_bad_length"),
    ("invalid incompat_flags", "rx_bad_flags"),
    ("Invalid signature", "rx_bad_signature"),
)


@dataclass
class RxCounters:
    """Datagram counters: inputs = accepted + the sum of the rejections."""

    datagrams: int = 0
    accepted: int = 0
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(REJECTIONS, 0))

    def as_dict(self) -> dict[str, int]:
        return {"datagrams": self.datagrams, "accepted": self.accepted, **self.rejected}

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


@dataclass(frozen=True, slots=True)
class Decoded:
    """The frames of one datagram, or the reason it was rejected."""

    messages: tuple[mavlink.MAVLink_message, ...]
    problem: str | None


def decode_datagram(data: bytes) -> Decoded:
    """Parse one datagram completely; any bad part rejects all of it."""
    if not data:
        return Decoded((), "rx_empty")
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    try:
        messages = parser.parse_buffer(data) or []
    except mavlink.MAVError:  # robust mode reports as BAD_DATA; this is a last guard
        return Decoded((), "rx_malformed")
    for message in messages:
        if isinstance(message, mavlink.MAVLink_bad_data):
            return Decoded((), _bad_data_counter(str(message.reason)))
        if isinstance(message, mavlink.MAVLink_unknown):
            return Decoded((), "rx_unknown_msgid")
    if parser.buf_len() > 0:
        return Decoded((), "rx_truncated")
    if not messages:
        return Decoded((), "rx_truncated")
    return Decoded(tuple(messages), None)


def _bad_data_counter(reason: str) -> str:
    for prefix, counter in _BAD_DATA_REASONS:
        if reason.startswith(prefix):
            return counter
    return "rx_malformed"
