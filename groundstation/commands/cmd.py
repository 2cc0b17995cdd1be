"""`groundstation cmd`: send one signed operator command and print the ground station's reply.

    groundstation cmd goal X_M Y_M | land | abort | kill --confirm
                      [--vehicle V] [--connect ENDPOINT] [--zenoh-config FILE] [--key FILE]

The command is signed with the operator key (`groundstation.bus.credential`: created on first
use in $XDG_CONFIG_HOME/groundstation/, owner-only), sent as a zenoh query to
`groundstation/<vehicle>/cmd/<kind>` over a client session (default tcp/127.0.0.1:7447,
multicast scouting off; `--zenoh-config` adds a lab's TLS or user and password), and the
reply is printed as one JSON line; a refused zenoh authentication is an error within 2 s.
Exit status: 0 accepted, 1 refused (the reply says why), 2 bad input or no ground station.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh

from groundstation.bus import credential, schema
from groundstation.bus.zenoh_bus import open_client
from groundstation.commands.watch import add_connection_arguments
from groundstation.errors import InputError

REPLY_TIMEOUT_S = 3.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=schema.COMMAND_KINDS,
                        help="goal X_M Y_M: fly there; land: land where it is; abort: stop "
                             "moving, hold, then land; kill --confirm: stop the motors, in "
                             "the air too")
    parser.add_argument("coordinates", nargs="*", type=float, metavar="X_M Y_M",
                        help="the goal, metres in the room frame (goal only)")
    parser.add_argument("--confirm", action="store_true",
                        help="confirm a kill (the motors stop wherever the drone is)")
    parser.add_argument("--vehicle", default="drone1", help="the vehicle (default drone1)")
    add_connection_arguments(parser)
    parser.add_argument("--key", type=Path, metavar="FILE",
                        help="the operator key file (default "
                             "$XDG_CONFIG_HOME/groundstation/operator.key)")


def command_body(kind: schema.CommandKind, coordinates: Sequence[float], *,
                 confirm: bool = False) -> dict[str, Any]:
    """The command's JSON object (before signing); also the live page's (`view`)."""
    body: dict[str, Any] = {"schema": schema.COMMAND_SCHEMAS[kind],
                            "request_id": uuid.uuid4().hex[:12]}
    if kind == "goal":
        if len(coordinates) != 2 or not all(map(math.isfinite, coordinates)):
            raise InputError("goal needs two finite numbers: X_M Y_M (metres, room frame)")
        body["x_m"], body["y_m"] = coordinates
    elif coordinates:
        raise InputError(f"{kind} takes no coordinates")
    if kind == "kill":
        if not confirm:
            raise InputError("kill stops the motors, in the air too: add --confirm "
                             "(`abort` holds position, then lands)")
        body["confirm"] = schema.KILL_CONFIRMATION
    elif confirm:
        raise InputError("--confirm is for kill only")
    return body


def send_signed(session: zenoh.Session, key: bytes, vehicle: str, kind: schema.CommandKind,
                body: dict[str, Any]) -> dict[str, Any]:
    """Sign `body`, send it as the query for `kind`, return the ground station's reply
    (blocks up to REPLY_TIMEOUT_S; an InputError when no reply comes)."""
    key_expr = schema.command_key(vehicle, kind)
    payload = schema.to_json(credential.sign(key, key_expr, body, unix_time_s=time.time()))
    replies = [r.ok.payload.to_bytes() for r in session.get(
        key_expr, payload=payload, timeout=REPLY_TIMEOUT_S) if r.ok is not None]
    if not replies:
        raise InputError(f"no reply on {key_expr} within {REPLY_TIMEOUT_S:g} s (is "
                         f"`groundstation fly` running with vehicle {vehicle!r}?)")
    answer: dict[str, Any] = json.loads(replies[0])
    return answer


def run(args: argparse.Namespace) -> int:
    vehicle = schema.check_vehicle_name(args.vehicle)
    body = command_body(args.kind, args.coordinates, confirm=args.confirm)
    key = credential.load_or_create_key(args.key or credential.default_key_path())
    session = open_client(args.connect or [], args.zenoh_config)
    try:
        answer = send_signed(session, key, vehicle, args.kind, body)
    finally:
        session.close()  # type: ignore[no-untyped-call]
    print(json.dumps(answer))
    return 0 if answer.get("accepted") is True else 1


if __name__ == "__main__":  # also runnable as `python -m groundstation.commands.cmd`
    from groundstation.cli import main

    sys.exit(main(["cmd", *sys.argv[1:]]))
