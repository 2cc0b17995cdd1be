"""`groundstation watch`: print the live state of every vehicle heard on the zenoh bus.

It opens a zenoh client session to the ground station's endpoint (default
tcp/127.0.0.1:7447, multicast scouting off), subscribes to `groundstation/*/state` and
`groundstation/*/moving` and shows one line per vehicle (its name in its own colour on a
terminal), each followed by what its flight core tracks that moves (the other vehicles, moving
range objects) with where it predicts them at the end of its horizon, refreshed `--rate-hz`
times a second (in place on a terminal, appended otherwise); `--json` prints every message as
it arrives instead. Ctrl-C ends it cleanly.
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
COLOURS = (34, 32, 33, 35, 36, 31)  # ANSI foregrounds, one a vehicle in the order heard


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
                        help="print each state and moving message as it arrives, one JSON "
                             "object a line")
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
        subscribers = [session.declare_subscriber(f"{schema.KEY_ROOT}/{vehicle}/{topic}",
                                                  on_sample) for topic in ("state", "moving")]
        try:
            return _show(inbox, args, sys.stdout)
        finally:
            for subscriber in subscribers:
                subscriber.undeclare()  # type: ignore[no-untyped-call]
    finally:
        session.close()  # type: ignore[no-untyped-call]


def _show(inbox: queue.Queue[zenoh.Sample], args: argparse.Namespace, out: TextIO) -> int:
    seen: dict[str, _Seen] = {}
    moving: dict[str, dict[str, Any]] = {}  # each vehicle's newest `moving` message
    colours: dict[str, int] = {}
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
            message = None if sample is None else _parse(sample)
            if sample is not None and message is None:
                bad += 1
            elif message is not None:
                name = str(message.get("vehicle", sample.key_expr if sample else ""))
                colours.setdefault(name, COLOURS[len(colours) % len(COLOURS)])
                if message["schema"] == schema.MOVING:
                    moving[name] = message
                else:
                    received += 1
                    old = seen.get(name)
                    seen[name] = _Seen(message, time.monotonic(),
                                       (old.messages if old else 0) + 1)
                if args.json:
                    print(json.dumps(message), file=out, flush=True)
            if not args.json and time.monotonic() >= next_draw_s and seen:
                next_draw_s += period_s
                lines = []
                for name, s in sorted(seen.items()):
                    shown = f"\x1b[1;{colours[name]}m{name:<12}\x1b[0m" if in_place else name
                    lines.append(_line(shown, s, time.monotonic()))
                    lines += [_moving_line(o) for o in moving.get(name, {}).get("objects", [])
                              if isinstance(o, dict)]
                if in_place and lines_drawn:
                    lines += [""] * (lines_drawn - len(lines))  # a tracked object went: blank it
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
    """A `state` (any version) or a `groundstation.moving/1` message; None for anything else."""
    try:
        data = json.loads(sample.payload.to_bytes())
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict):
        return None
    name = str(data.get("schema", ""))
    if name.startswith(schema.STATE.split("/")[0] + "/") or (
            name == schema.MOVING and isinstance(data.get("objects"), list)):
        return data
    return None


def _moving_line(tracked: dict[str, Any]) -> str:
    """One thing a vehicle tracks that moves: where it was seen, where it is predicted last."""

    def num(source: dict[str, Any], key: str, fmt: str) -> str:
        return _number(source.get(key), fmt)

    prediction = [p for p in tracked.get("prediction") or [] if isinstance(p, dict)]
    ahead = (f"  -> x {num(prediction[-1], 'x_m', '6.2f')} y {num(prediction[-1], 'y_m', '6.2f')}"
             f" m in {num(prediction[-1], 'ahead_s', '.1f')} s" if prediction else "")
    return (f"  tracks {tracked.get('key', '?')!s:<14}"
            f" x {num(tracked, 'x_m', '6.2f')} y {num(tracked, 'y_m', '6.2f')} m"
            f"  v {num(tracked, 'vx_mps', '5.2f')} {num(tracked, 'vy_mps', '5.2f')} m/s"
            f"  r {num(tracked, 'radius_m', '.2f')} m  sigma {num(tracked, 'sigma_m', '.3f')} m"
            f"  age {num(tracked, 'age_s', '.1f')} s{ahead}")


def _number(value: object, fmt: str) -> str:
    return format(value, fmt) if isinstance(value, int | float) else "-"


def _line(name: str, seen: _Seen, now_s: float) -> str:
    s = seen.state

    def num(section: str, key: str, fmt: str) -> str:
        return _number((s.get(section) or {}).get(key) if section else s.get(key), fmt)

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
