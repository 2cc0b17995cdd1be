"""Listen to a running ground station's state with nothing but zenoh and json.

    python examples/subscribe_state.py [--connect tcp/127.0.0.1:7447] [--vehicle drone1]
    python examples/subscribe_state.py --goal 3.0 2.5        # and send a goal first

Prints one line per `groundstation/<vehicle>/state` message (15 per second while flying)
until Ctrl-C. Reading the state needs no credential; a goal is a command, signed with the
operator key ($XDG_CONFIG_HOME/groundstation/operator.key, made on first use) as
docs/zenoh-schema.md describes, and the ground station's reply is printed.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import zenoh

from groundstation.bus import credential


def session(endpoint: str) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")  # no multicast, loopback only
    return zenoh.open(config)


def on_state(sample: zenoh.Sample) -> None:
    state = json.loads(sample.payload.to_bytes())
    if state.get("schema") != "groundstation.state/1":
        return
    pose = state["pose"]
    print(f"{state['vehicle']} t={state['time_s']} s {state['phase']:<10} "
          f"x={pose['x_m']} y={pose['y_m']} z={pose['z_m']} m yaw={pose['yaw_rad']} rad "
          f"fresh={state['estimate']['fresh']} path error={state['path']['error_m']} m",
          flush=True)


def send_goal(s: zenoh.Session, vehicle: str, x_m: float, y_m: float) -> None:
    key_expr = f"groundstation/{vehicle}/cmd/goal"
    goal = {"schema": "groundstation.cmd.goal/1", "x_m": x_m, "y_m": y_m,
            "request_id": "example"}
    key = credential.load_or_create_key(credential.default_key_path())
    # The signature covers the key expression, the goal, a timestamp and a nonce.
    payload = json.dumps(credential.sign(key, key_expr, goal, unix_time_s=time.time()))
    for reply in s.get(key_expr, payload=payload, timeout=3.0):
        if reply.ok is not None:
            answer = json.loads(reply.ok.payload.to_bytes())
            verdict = "accepted" if answer["accepted"] else f"rejected: {answer['reason']}"
            print(f"goal ({x_m}, {y_m}) {verdict}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", default="tcp/127.0.0.1:7447")
    parser.add_argument("--vehicle", default="*")
    parser.add_argument("--goal", nargs=2, type=float, metavar=("X_M", "Y_M"))
    args = parser.parse_args()
    try:
        s = session(args.connect)
    except zenoh.ZError as exc:
        print(f"cannot reach {args.connect}: {exc}", file=sys.stderr)
        return 2
    try:
        if args.goal:
            send_goal(s, args.vehicle if args.vehicle != "*" else "drone1", *args.goal)
        s.declare_subscriber(f"groundstation/{args.vehicle}/state", on_state)
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return 0
    finally:
        s.close()


if __name__ == "__main__":
    sys.exit(main())
