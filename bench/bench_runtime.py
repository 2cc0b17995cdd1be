"""Runtime figures: the 15 Hz loop during a real-time flight, and the lockstep speed-up.

Prints, from one run, for the default room (configs/fig14_room.toml):

- real time: `python -m sim_bridge` in its own process (so the CPU measured is the ground
  station's alone), the ground station in this one over real UDP and HTTP, localization in
  its worker thread. Per flight: tick compute time p50 / p99, latency p99 (frame capture to
  command sent), tick start lateness p99, overruns per 1,000 ticks, and the CPU share of one
  core (process CPU time over wall time, every thread included);
- lockstep: the same mission with the in-process emulator on the lockstep clock: simulated
  seconds per wall second (the speed-up against real time).

Each is measured twice in the same run: with the tile localization, and with the
localization disabled, fixes fed from the emulator's truth instead (over zenoh from
sim_bridge in real time, from the SimDrone in lockstep), so that the ratios show where the
time goes. Flight logs go to a temporary folder.

Usage: python bench/bench_runtime.py
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import percentiles
from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.link.mavlink.params import MavlinkParams
from groundstation.link.waiting import EventLoopClock
from groundstation.localization.fix import Fix
from groundstation.ports import Clock, DroneLink
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
from groundstation.runtime.flight_loop import FlightRuntime, Localize, tile_localizer
from groundstation.runtime.setup import FlightSetup, load_setup
from groundstation.runtime.summary import summarize
from groundstation.types import CameraFrame, Telemetry
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.inprocess_link import LockstepEmulator
from tests.support.ports import free_tcp_port, free_udp_port

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "configs" / "fig14_room.toml"


@dataclass(frozen=True)
class Figures:
    compute_p50_ms: float
    compute_p99_ms: float
    locate_p50_ms: float  # one frame's localization (0 when fed from the truth)
    locate_p99_ms: float
    latency_p99_ms: float
    lateness_p99_ms: float
    overruns_per_1000: float
    cpu_share: float  # of one core
    sim_s: float
    wall_s: float
    outcome: str


def truth_fix(x_m: float, y_m: float, yaw_rad: float, z_m: float) -> Fix:
    return Fix(x_m, y_m, yaw_rad, z_m, 1.0, (0, 0), 1)


async def fly(setup: FlightSetup, link: DroneLink, clock: Clock, localize: Localize,
              folder: Path, *, inline: bool) -> tuple[list[dict[str, Any]], float, float]:
    """One flight; its records, wall seconds and process CPU seconds."""
    path = folder / f"flight-{time.monotonic_ns()}.jsonl"
    with FlightLogWriter(path) as writer:
        runtime = FlightRuntime(setup.scenario, link=link, clock=clock, localize=localize,
                                params=setup.runtime, control=setup.control, plant=setup.plant,
                                planner=setup.planner, log_writer=writer,
                                inline_localization=inline)
        wall, cpu = time.monotonic(), time.process_time()
        await runtime.run()
        wall, cpu = time.monotonic() - wall, time.process_time() - cpu
    return list(read_flight_log(path)), wall, cpu


def figures(records: list[dict[str, Any]], wall_s: float, cpu_s: float) -> Figures:
    summary = summarize(records, log="", plot=None)
    ticks = [r for r in records if r["kind"] == "tick"]
    lateness = [t["timing"]["lateness_ms"] for t in ticks]
    locate_p50_ms, locate_p99_ms = percentiles(
        [f["compute_ms"] for t in ticks for f in t["fixes"] if f is not None], (50, 99))
    return Figures(
        compute_p50_ms=summary["tick_compute_ms_p50"],
        compute_p99_ms=summary["tick_compute_ms_p99"],
        locate_p50_ms=locate_p50_ms,
        locate_p99_ms=locate_p99_ms,
        latency_p99_ms=summary["latency_ms_p99"] or float("nan"),
        lateness_p99_ms=percentiles(lateness, (99,))[0],
        overruns_per_1000=1000.0 * summary["overruns"] / max(1, summary["ticks"]),
        cpu_share=cpu_s / wall_s,
        sim_s=ticks[-1]["t_s"] if ticks else 0.0,
        wall_s=wall_s,
        outcome=summary["outcome"],
    )


def realtime(setup: FlightSetup, folder: Path, *, tiles: bool) -> Figures:
    """Against `python -m sim_bridge` in its own process, over UDP, in real time."""
    gcs, zenoh_port = free_udp_port(), free_tcp_port()
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_bridge", "--scenario", str(SCENARIO), "--mavlink-port", "0",
         "--camera-port", "0", "--mavlink-gcs", f"127.0.0.1:{gcs}",
         "--zenoh-listen", f"tcp/127.0.0.1:{zenoh_port}"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    truth: dict[str, Any] = {}
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", "[]")
    config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{zenoh_port}"]))
    try:
        assert sim.stdout is not None
        for line in sim.stdout:  # wait until it serves
            if "clock: real time" in line:
                break
        session = zenoh.open(config)
        try:
            session.declare_subscriber(
                "sim/drone1/truth",
                lambda s: truth.update(json.loads(s.payload.to_bytes())))
            link = MavlinkUdpLink.from_uri(f"mavlink+udp://127.0.0.1:{gcs}",
                                           MavlinkParams(takeoff_altitude_m=1.2))

            def from_truth(frame: CameraFrame, telemetry: Telemetry | None) -> Fix | None:
                state = dict(truth)
                return truth_fix(state["x_m"], state["y_m"], state["yaw_rad"],
                                 state["z_m"]) if state else None

            localize = tile_localizer(setup.localizer()) if tiles else from_truth
            records, wall, cpu = asyncio.run(fly(setup, link, EventLoopClock(), localize,
                                                 folder, inline=False))
        finally:
            session.close()  # type: ignore[no-untyped-call]
    finally:
        sim.terminate()
        sim.wait(20)
        if sim.stdout is not None:
            sim.stdout.close()
    return figures(records, wall, cpu)


def lockstep(setup: FlightSetup, folder: Path, *, tiles: bool) -> Figures:
    async def run() -> tuple[list[dict[str, Any]], float, float]:
        scenario = setup.scenario
        async with LockstepEmulator(scenario, sim_config_from_scenario(scenario)) as emu:
            def from_truth(frame: CameraFrame, telemetry: Telemetry | None) -> Fix | None:
                pose = emu.sim.pose
                return truth_fix(pose.x_m, pose.y_m, pose.yaw_rad, pose.z_m)

            localize = tile_localizer(setup.localizer()) if tiles else from_truth
            return await fly(setup, emu.link, emu.clock, localize, folder, inline=True)

    return figures(*asyncio.run(run()))


def report(name: str, with_tiles: Figures, truth_fed: Figures,
           keys: tuple[tuple[str, Callable[[Figures], float], str], ...]) -> None:
    print(f"\n{name}: tile localization vs fixes fed from the truth "
          f"({with_tiles.outcome} / {truth_fed.outcome})")
    print(f"  {'figure':<28}{'tiles':>12}{'truth-fed':>12}{'ratio':>10}")
    for label, get, unit in keys:
        a, b = get(with_tiles), get(truth_fed)
        ratio = f"{a / b:10.2f}" if b else f"{'n/a':>10}"
        print(f"  {label:<28}{a:>10.3f}{unit:<2}{b:>10.3f}{unit:<2}{ratio}")


def main() -> int:
    setup = load_setup(SCENARIO)
    with tempfile.TemporaryDirectory() as temp:
        folder = Path(temp)
        rt_tiles = realtime(setup, folder, tiles=True)
        rt_truth = realtime(setup, folder, tiles=False)
        ls_tiles = lockstep(setup, folder, tiles=True)
        ls_truth = lockstep(setup, folder, tiles=False)
    report("real time (ground station process only)", rt_tiles, rt_truth, (
        ("tick compute p50", lambda f: f.compute_p50_ms, "ms"),
        ("tick compute p99", lambda f: f.compute_p99_ms, "ms"),
        ("localize a frame p50 (thread)", lambda f: f.locate_p50_ms, "ms"),
        ("localize a frame p99 (thread)", lambda f: f.locate_p99_ms, "ms"),
        ("latency p99 (capture->send)", lambda f: f.latency_p99_ms, "ms"),
        ("tick lateness p99", lambda f: f.lateness_p99_ms, "ms"),
        ("overruns per 1,000 ticks", lambda f: f.overruns_per_1000, ""),
        ("CPU share of one core", lambda f: f.cpu_share, ""),
    ))
    print(f"  (tick budget 66.7 ms: compute p99 is {rt_tiles.compute_p99_ms / 66.667:.3f} of "
          f"it with tiles; flights of {rt_tiles.wall_s:.1f} s and {rt_truth.wall_s:.1f} s)")
    report("lockstep (emulator in process)", ls_tiles, ls_truth, (
        ("speed-up vs real time", lambda f: f.sim_s / f.wall_s, "x"),
        ("tick compute p50", lambda f: f.compute_p50_ms, "ms"),
        ("tick compute p99", lambda f: f.compute_p99_ms, "ms"),
        ("wall time of the flight", lambda f: f.wall_s, "s"),
    ))
    print(f"  ({ls_tiles.sim_s:.1f} simulated s each; in lockstep the tick reads the tiles "
          "inline, so its compute includes them; the speed-up also pays for the emulator's "
          "physics and camera rendering)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
