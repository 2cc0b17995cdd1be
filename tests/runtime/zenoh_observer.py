"""A third process on the ground station's zenoh bus, for the real-time test.

    python -m tests.runtime.zenoh_observer --connect tcp/127.0.0.1:PORT --out FILE
        [--vehicle drone1] [--goal X_M Y_M] [--duration-s S]

It records every `groundstation/<vehicle>/state` message with its receive time (and every
path, obstacles and events payload), and, the
first time the state says `hover` (arrived), sends `--goal` on `groundstation/<vehicle>/cmd/goal`
as a zenoh get and records the reply. It stops once the state says `landed` after the goal
(or after `--duration-s`) and writes one JSON object to FILE.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from typing import Any

import zenoh

from groundstation.bus import credential


def open_session(endpoint: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", "[]")
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    return zenoh.open(config)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--vehicle", default="drone1")
    parser.add_argument("--goal", nargs=2, type=float)
    parser.add_argument("--duration-s", type=float, default=120.0)
    args = parser.parse_args()
    states: list[tuple[float, str, float]] = []  # (receive monotonic s, phase, payload time_s)
    lock = threading.Lock()
    hovering = threading.Event()
    landed = threading.Event()

    def on_state(sample: zenoh.Sample) -> None:
        state = json.loads(sample.payload.to_bytes())
        with lock:
            states.append((time.monotonic(), state["phase"], state["time_s"]))
        if state["phase"] == "hover":
            hovering.set()
        if state["phase"] == "landed":
            landed.set()

    others: list[dict[str, Any]] = []  # path, obstacles, events payloads, in order

    def on_other(sample: zenoh.Sample) -> None:
        payload = json.loads(sample.payload.to_bytes())
        with lock:
            others.append(payload)

    session = open_session(args.connect)
    replies: list[dict[str, Any]] = []
    try:
        subscriber = session.declare_subscriber(f"groundstation/{args.vehicle}/state", on_state)
        topics = [session.declare_subscriber(f"groundstation/{args.vehicle}/{topic}", on_other)
                  for topic in ("path", "obstacles", "events")]
        deadline = time.monotonic() + args.duration_s
        if args.goal is not None and hovering.wait(args.duration_s):
            landed.clear()  # from now on, the landing after the new goal
            key_expr = f"groundstation/{args.vehicle}/cmd/goal"
            goal = {"schema": "groundstation.cmd.goal/1", "x_m": args.goal[0],
                    "y_m": args.goal[1], "request_id": "observer"}
            operator_key = credential.load_or_create_key(credential.default_key_path())
            payload = json.dumps(credential.sign(operator_key, key_expr, goal,
                                                 unix_time_s=time.time()))
            for reply in session.get(key_expr, payload=payload, timeout=5.0):
                if reply.ok is not None:
                    replies.append(json.loads(reply.ok.payload.to_bytes()))
        landed.wait(max(0.0, deadline - time.monotonic()))
        for declared in (subscriber, *topics):
            declared.undeclare()  # type: ignore[no-untyped-call]
    finally:
        session.close()  # type: ignore[no-untyped-call]
    with lock:
        record = {"states": states, "replies": replies, "others": others}
    with open(args.out, "w", encoding="utf-8") as out:
        json.dump(record, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
