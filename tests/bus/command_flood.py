"""A command flood from another process (R16), so the sender does not share the bus's GIL.

    python -m tests.bus.command_flood --connect tcp/127.0.0.1:PORT --seconds S --per-second N

Sends N valid (signed with the operator key of $XDG_CONFIG_HOME) goals and N invalid commands
a second, waits for every query to finish and prints one JSON object: queries sent, finished,
the replies by outcome, and how long the sending took.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from typing import Any

import zenoh

from groundstation.bus import credential
from tests.bus.test_schema import GOAL
from tests.bus.zenoh_fixtures import other_session, signed

CMD = "groundstation/drone1/cmd/"
ABORT = {"schema": "groundstation.cmd.abort/1", "request_id": "a1"}


class _Flood:
    """Queries sent from a thread with callbacks: every reply and every finished query."""

    def __init__(self, session: zenoh.Session) -> None:
        self.session = session
        self.sent = self.finished = 0
        self.duration_s = 0.0
        self.outcomes: dict[str, int] = {"accepted": 0, "rate limited": 0, "refused": 0}
        self._lock = threading.Lock()

    def _on_reply(self, reply: zenoh.Reply) -> None:
        answer: dict[str, Any] = json.loads(reply.ok.payload.to_bytes()) if reply.ok else {}
        outcome = ("accepted" if answer.get("accepted") else "rate limited"
                   if "rate limited" in answer.get("reason", "") else "refused")
        with self._lock:
            self.outcomes[outcome] += 1

    def _on_done(self) -> None:
        with self._lock:
            self.finished += 1

    def send(self, key: str, payload: bytes) -> None:
        self.sent += 1
        self.session.get(key, zenoh.handlers.Callback(self._on_reply, self._on_done),
                         payload=payload, timeout=10.0)

    def run(self, seconds: float, per_second: int) -> None:
        """`per_second` valid goals and as many invalid commands each second."""
        goal, start = json.loads(GOAL), time.monotonic()
        key = credential.load_or_create_key(credential.default_key_path())
        invalid = [b"[" * 4000, json.dumps(ABORT).encode(), b"{nope",
                   signed("drone1", "goal", goal, key=b"k" * 32)]
        for i in range(int(seconds * per_second)):
            self.send(CMD + "goal", signed("drone1", "goal", goal, key=key))
            self.send(CMD + ("goal", "abort", "land", "kill")[i % 4], invalid[i % 4])
            time.sleep(max(0.0, start + (i + 1) / per_second - time.monotonic()))
        self.duration_s = time.monotonic() - start


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--per-second", type=int, default=1000)
    args = parser.parse_args()
    session = other_session(args.port)
    try:
        time.sleep(0.3)  # the queryables reach this session
        flood = _Flood(session)
        flood.run(args.seconds, args.per_second)
        deadline = time.monotonic() + 15.0
        while flood.finished < flood.sent and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        session.close()  # type: ignore[no-untyped-call]
    print(json.dumps({"sent": flood.sent, "finished": flood.finished,
                      "outcomes": flood.outcomes, "duration_s": flood.duration_s}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
