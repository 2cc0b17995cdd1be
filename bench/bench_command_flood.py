"""R16's timing: how late the 15 Hz tick runs under a command flood, against the same flight
without one, in the same run.

    python bench/bench_command_flood.py [--seconds 10] [--per-second 1000]

Three real-time flights of the default room, each against `python -m sim_bridge` in its own
process over UDP, the ground station in this process with its zenoh bus on a free port:

- quiet: no flood;
- flood: tests/bus/command_flood.py from another process, from the start of path following,
  on the command keys this ground station serves (valid signed goals and as many invalid
  commands, each `--per-second`);
- unserved: the same sender while this ground station serves another vehicle's keys, so the
  machine pays for the sender as before and the bus for nothing.

Per flight, over the flood's window (the same window of the quiet flight): the tick lateness
(a tick's start after its deadline, from the flight log) p50 / p99 / max, the loop's own
lateness (5 ms probes beside the tick, bench/bench_link.py's), and the outcome; then the
ratios of the floods' p99 to the quiet one's, and the R16 goal (tick lateness p99 < 10 ms).
The operator key lives in a temporary $XDG_CONFIG_HOME for the run.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.bench_link import loop_lags_ms
from bench.timing import percentiles
from groundstation.bus.zenoh_bus import ZenohBus
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import MavlinkParams
from groundstation.link.waiting import EventLoopClock
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
from groundstation.runtime.flight_loop import FlightRuntime, TickView, tile_localizer
from groundstation.runtime.setup import FlightSetup, load_setup
from groundstation.runtime.summary import summarize
from tests.runtime.processes import end_all, start_emulator
from tests.support.ports import free_tcp_port

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "configs" / "fig14_room.toml"
SERVED, UNSERVED = "drone1", "drone9"  # the sender's keys are drone1's
GOAL_P99_MS = 10.0


@dataclass(frozen=True)
class Window:
    tick_ms: tuple[float, float, float]  # lateness p50, p99, max
    loop_ms: tuple[float, float, float]
    ticks: int
    outcome: str
    answered: str


async def flight(setup: FlightSetup, folder: Path, *, vehicle: str, flood_s: float,
                 per_second: int | None) -> Window:
    """One flight; with `per_second`, the flood from the start of path following."""
    sim, gcs = start_emulator(SCENARIO, seed=1)
    port = free_tcp_port()
    params = dataclasses.replace(setup.runtime, vehicle=vehicle, zenoh=dataclasses.replace(
        setup.runtime.zenoh, listen=(f"tcp/127.0.0.1:{port}",)))
    following = asyncio.Event()
    seen_t_s = [0.0]  # the newest tick's time (since the flight's start)

    def watch(view: TickView) -> None:
        seen_t_s[0] = view.t_s
        if view.phase.value == "follow":
            following.set()

    log = folder / f"flight-{time.monotonic_ns()}.jsonl"
    answered = "-"
    try:
        link = MavlinkUdpLink.from_uri(f"mavlink+udp://127.0.0.1:{gcs}",
                                       MavlinkParams(takeoff_altitude_m=1.2))
        with FlightLogWriter(log) as writer:
            async with ZenohBus(params.zenoh) as bus:
                runtime = FlightRuntime(
                    setup.scenario, link=link, clock=EventLoopClock(),
                    localize=tile_localizer(setup.localizer()), params=params,
                    control=setup.control, plant=setup.plant, planner=setup.planner, bus=bus,
                    log_writer=writer, on_tick=watch)
                flying = asyncio.ensure_future(runtime.run())
                await following.wait()
                began_t_s = seen_t_s[0]
                sender = None if per_second is None else await asyncio.create_subprocess_exec(
                    sys.executable, "-m", "tests.bus.command_flood", "--port", str(port),
                    "--seconds", str(flood_s), "--per-second", str(per_second), cwd=REPO,
                    stdout=asyncio.subprocess.PIPE)
                loop_lags = await loop_lags_ms(flood_s, None)
                ended_t_s = seen_t_s[0]
                if sender is not None:
                    answered = (await sender.communicate())[0].decode().strip()
                await flying
    finally:
        end_all(sim)
    records = list(read_flight_log(log))
    window = [r["timing"]["lateness_ms"] for r in records
              if r["kind"] == "tick" and began_t_s <= r["t_s"] <= ended_t_s]
    p50, p99, worst = percentiles(window, (50, 99, 100))
    l50, l99, lworst = percentiles(loop_lags, (50, 99, 100))
    return Window((p50, p99, worst), (l50, l99, lworst), len(window),
                  summarize(records, log="", plot=None)["outcome"], answered)


def line(label: str, w: Window) -> str:
    return (f"  {label:<10} tick lateness p50 {w.tick_ms[0]:6.2f} ms, p99 {w.tick_ms[1]:6.2f} ms,"
            f" max {w.tick_ms[2]:7.2f} ms ({w.ticks} ticks); loop p99 {w.loop_ms[1]:6.2f} ms, "
            f"max {w.loop_ms[2]:7.2f} ms; outcome {w.outcome}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--per-second", type=int, default=1000)
    args = parser.parse_args()
    setup = load_setup(SCENARIO)
    with tempfile.TemporaryDirectory() as temp:
        os.environ["XDG_CONFIG_HOME"] = str(Path(temp) / "config")  # the run's operator key
        folder = Path(temp)

        def fly(vehicle: str, per_second: int | None) -> Window:
            return asyncio.run(flight(setup, folder, vehicle=vehicle, flood_s=args.seconds,
                                      per_second=per_second))

        quiet = fly(SERVED, None)
        flooded = fly(SERVED, args.per_second)
        unserved = fly(UNSERVED, args.per_second)
    print(f"R16: tick lateness over {args.seconds:g} s of path following, a flood of "
          f"{args.per_second:,} valid + {args.per_second:,} invalid commands a second "
          f"(tests/bus/command_flood.py, another process) against none")
    print(line("quiet", quiet))
    print(line("flood", flooded) + f"\n    sender: {flooded.answered}")
    print(line("unserved", unserved) + f"\n    sender: {unserved.answered}")
    for label, w in (("flood", flooded), ("unserved", unserved)):
        print(f"  {label}/quiet: tick p99 {w.tick_ms[1] / max(quiet.tick_ms[1], 1e-3):5.2f} x,"
              f" loop p99 {w.loop_ms[1] / max(quiet.loop_ms[1], 1e-3):5.2f} x")
    print(f"  R16 goal, tick lateness p99 < {GOAL_P99_MS:g} ms under the flood: "
          f"{'met' if flooded.tick_ms[1] < GOAL_P99_MS else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
