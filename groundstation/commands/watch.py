"""`groundstation watch`: print the live state of every vehicle heard on the zenoh bus.

It opens a zenoh client session to the ground station's endpoint (default
tcp/127.0.0.1:7447, multicast scouting off), subscribes to `groundstation/*/state` and shows
one line per vehicle, refreshed `--rate-hz` times a second (in place on a terminal, appended
otherwise); `--json` prints every message as it arrives instead. Ctrl-C ends it cleanly.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import queue
import sys
import time
from dataclasses import dataclass
from typing import Any, TextIO

import zenoh

from groundstation.bus import schema
from groundstation.bus.settings import DEFAULT_ENDPOINT
from groundstation.bus.zenoh_bus import open_client
from groundstation.cli_args import count, number_in
from groundstation.errors import InputError

SILENT_AFTER_S = 1.0  # a vehicle quieter than this is shown as silent


def add_connection_arguments(parser: argparse.ArgumentParser) -> None:
    """`--connect` and `--zenoh-config`, for every operator tool (`watch`, `cmd`)."""
    parser.add_argument("--connect", action="append", metavar="ENDPOINT",
                        help=f"zenoh endpoint of the ground station (repeatable; default "
                             f"{DEFAULT_ENDPOINT})")
    parser.add_argument("--zenoh-config", metavar="FILE", default="",
                        help="a zenoh JSON5 config applied first (TLS, user and password: "
                             "docs/zenoh-schema.md)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_connection_arguments(parser)  # reading the state needs no operator key
    parser.add_argument("--vehicle", default="*", help="only this vehicle (default: all)")
    parser.add_argument("--json", action="store_true",
                        help="print each state message as it arrives, one JSON object a line")
    parser.add_argument("--rate-hz", type=number_in(0.1, 100.0), default=2.0,
                        help="display refresh rate (default 2)")
    parser.add_argument("--count", type=count, default=0,
                        help="exit after this many state messages (default: run until Ctrl-C)")
    parser.add_argument("--duration-s", type=number_in(0.0, math.inf), default=0.0,
                        help="exit after this many seconds (default: run until Ctrl-C)")


@dataclass
class _Seen:
    state: dict[str, Any]
    received_s: float
    messages: int


def run(args: argparse.Namespace) -> int:
    if args.rate_hz <= 0 or not math.isfinite(args.rate_hz):
        raise InputError(f"--rate-hz must be a positive number, got {args.rate_hz}")
    vehicle = args.vehicle if args.vehicle == "*" else schema.check_vehicle_name(args.vehicle)
    session = open_client(args.connect or [], args.zenoh_config)
    inbox: queue.Queue[zenoh.Sample] = queue.Queue(maxsize=1000)

    def on_sample(sample: zenoh.Sample) -> None:  # zenoh's thread
        with contextlib.suppress(queue.Full):  # the display is behind: the next one will do
            inbox.put_nowait(sample)

    try:
        subscriber = session.declare_subscriber(f"{schema.KEY_ROOT}/{vehicle}/state", on_sample)
        try:
            return _show(inbox, args, sys.stdout)
        finally:
            subscriber.undeclare()  # type: ignore[no-untyped-call]
    finally:
        session.close()  # type: ignore[no-untyped-call]


def _show(inbox: queue.Queue[zenoh.Sample], args: argparse.Namespace, out: TextIO) -> int:
    seen: dict[str, _Seen] = {}
    bad = received = 0
    start_s = time.monotonic()
    period_s = 1.0 / args.rate_hz
    next_draw_s = start_s
    lines_drawn = 0
    in_place = out.isatty() and not args.json
    try:
        while True:
            now_s = time.monotonic()
            if args.duration_s and now_s - start_s >= args.duration_s:
                break
            if args.count and received >= args.count:
                break
            try:
                sample = inbox.get(timeout=min(period_s, 0.1))
            except queue.Empty:
                sample = None
            if sample is not None:
                state = _parse(sample)
                if state is None:
                    bad += 1
                else:
                    received += 1
                    name = str(state.get("vehicle", sample.key_expr))
                    old = seen.get(name)
                    seen[name] = _Seen(state, time.monotonic(), (old.messages if old else 0) + 1)
                    if args.json:
                        print(json.dumps(state), file=out, flush=True)
            if not args.json and time.monotonic() >= next_draw_s and seen:
                next_draw_s += period_s
                lines = [_line(name, s, time.monotonic()) for name, s in sorted(seen.items())]
                if in_place and lines_drawn:
                    out.write(f"\x1b[{lines_drawn}F")
                out.write("".join(f"{line}\x1b[K\n" if in_place else f"{line}\n"
                                  for line in lines))
                out.flush()
                lines_drawn = len(lines)
    except KeyboardInterrupt:
        pass
    vehicles = ", ".join(f"{name} ({s.messages})" for name, s in sorted(seen.items())) or "none"
    print(f"watch: {received} state messages from {vehicles}"
          + (f"; {bad} malformed ignored" if bad else ""), file=sys.stderr)
    return 0


def _parse(sample: zenoh.Sample) -> dict[str, Any] | None:
    try:
        data = json.loads(sample.payload.to_bytes())
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict) or not str(data.get("schema", "")).startswith(
            schema.STATE.split("/")[0] + "/"):
        return None
    return data


def _line(name: str, seen: _Seen, now_s: float) -> str:
    s = seen.state

    def num(section: str, key: str, fmt: str) -> str:
        value = (s.get(section) or {}).get(key) if section else s.get(key)
        return format(value, fmt) if isinstance(value, int | float) else "-"

    yaw = (s.get("pose") or {}).get("yaw_rad")
    yaw_deg = f"{math.degrees(yaw):6.1f}" if isinstance(yaw, int | float) else "     -"
    fresh = "fresh" if (s.get("estimate") or {}).get("fresh") else "STALE"
    age_s = now_s - seen.received_s
    silent = f"  SILENT {age_s:.1f} s" if age_s > SILENT_AFTER_S else ""
    return (f"{name:<12} {s.get('phase', '?')!s:<10}"
            f" x {num('pose', 'x_m', '6.2f')} y {num('pose', 'y_m', '6.2f')}"
            f" z {num('pose', 'z_m', '5.2f')} m  yaw {yaw_deg} deg"
            f"  sigma {num('estimate', 'sigma_m', '.3f')} m {fresh}"
            f"  to goal {num('path', 'distance_to_goal_m', '.2f')} m"
            f"  path err {num('path', 'error_m', '.3f')} m"
            f"  bat {num('', 'battery_pct', '.0f')} %"
            f"  ticks {num('tick', 'count', 'd')} ({num('tick', 'overruns', 'd')} overruns,"
            f" p99 {num('tick', 'compute_ms_p99', '.1f')} ms){silent}")


if __name__ == "__main__":  # also runnable as `python -m groundstation.commands.watch`
    from groundstation.cli import main

    sys.exit(main(["watch", *sys.argv[1:]]))
