"""Runtime figures (issue 13), before and after, measured in the same run.

    python bench/bench_runtime.py [--before-rev 8c5afa0] [--before DIR] [--rounds N]

For the default room (configs/fig14_room.toml), each side flies:

- real time: `python -m sim_bridge` of that side in its own process (so the CPU measured is
  the ground station's alone), the ground station in the measuring process over real UDP and
  HTTP, localization in its worker thread: latency p99 (frame capture to the command sent
  with its fix), tick compute p50 / p99, one frame's localization in the worker p50, tick
  lateness p99, overruns per 1,000 ticks, the CPU share of one core (process CPU time over
  wall time, every thread included);
- lockstep: the same mission with the in-process emulator on the lockstep clock, with the
  tile localization and with fixes fed from the emulator's truth: simulated seconds per wall
  second. A few of its rendered frames are then read by `Localizer.locate` alone (no flight
  around it): the detector's own time, for the worker's figure to be set beside.

"before" is commit `--before-rev` (default 8c5afa0, the main before issue 13's remaining
work): `git archive REV groundstation sim_bridge` unpacked into a temporary directory (or
`--before DIR`, a tree holding both packages); "after" is this checkout. Each side is
measured by this script in a subprocess with its tree first on sys.path (this repo's
`bench` and `tests` helpers beside it), one side after the other, so both meet the same
load; a third column flies "after" with `[runtime] tick = "camera"` (the tick phase-locked
to the fixes; the others keep the tree's default). With `--rounds N` the three are flown
in turn N times (ABCABC...) and each figure is the median of its N. Flight logs go to a
temporary folder.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "configs" / "fig14_room.toml"
DETECTOR_FRAMES = 30  # rendered frames kept from the lockstep flight for the detector alone
DETECTOR_EVERY = 8  # one frame kept out of this many


async def fly(setup: Any, link: Any, clock: Any, localize: Any, folder: Path, *,
              inline: bool) -> tuple[list[dict[str, Any]], float, float]:
    """One flight; its records, wall seconds and process CPU seconds."""
    from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
    from groundstation.runtime.flight_loop import FlightRuntime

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


def figures(records: list[dict[str, Any]], wall_s: float, cpu_s: float) -> dict[str, Any]:
    from bench.timing import percentiles
    from groundstation.runtime.summary import summarize

    summary = summarize(records, log="", plot=None)
    ticks = [r for r in records if r["kind"] == "tick"]
    locate_ms = [f["compute_ms"] for t in ticks for f in t["fixes"] if f is not None]
    return {
        "outcome": summary["outcome"],
        "latency_p99_ms": summary["latency_ms_p99"],
        "compute_p50_ms": summary["tick_compute_ms_p50"],
        "compute_p99_ms": summary["tick_compute_ms_p99"],
        "locate_p50_ms": percentiles(locate_ms, (50,))[0] if locate_ms else 0.0,
        "lateness_p99_ms": percentiles([t["timing"]["lateness_ms"] for t in ticks], (99,))[0],
        "overruns_per_1000": 1000.0 * summary["overruns"] / max(1, summary["ticks"]),
        "cpu_share": cpu_s / wall_s,
        "speed_up": (ticks[-1]["t_s"] if ticks else 0.0) / wall_s,
    }


def realtime(setup: Any, tree: Path, folder: Path) -> dict[str, Any]:
    """Against the tree's `python -m sim_bridge` in its own process, over UDP, in real time."""
    from groundstation.link.mavlink.adapter import MavlinkUdpLink
    from groundstation.link.mavlink.params import MavlinkParams
    from groundstation.link.waiting import EventLoopClock
    from groundstation.runtime.flight_loop import tile_localizer
    from tests.support.ports import free_udp_port

    gcs = free_udp_port()
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_bridge", "--scenario", str(SCENARIO), "--mavlink-port", "0",
         "--camera-port", "0", "--mavlink-gcs", f"127.0.0.1:{gcs}"],
        cwd=tree, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert sim.stdout is not None
        for line in sim.stdout:  # wait until it serves
            if "clock: real time" in line:
                break
        link = MavlinkUdpLink.from_uri(f"mavlink+udp://127.0.0.1:{gcs}",
                                       MavlinkParams(takeoff_altitude_m=1.2))
        return figures(*asyncio.run(fly(setup, link, EventLoopClock(),
                                        tile_localizer(setup.localizer()), folder,
                                        inline=False)))
    finally:
        sim.terminate()
        sim.wait(20)
        if sim.stdout is not None:
            sim.stdout.close()


def lockstep(setup: Any, folder: Path, *, tiles: bool,
             kept: list[tuple[Any, Any]] | None = None) -> dict[str, Any]:
    """One lockstep flight, with the tile localization or fixes fed from the truth; with
    `kept`, every DETECTOR_EVERY-th frame read (with its telemetry) is kept there."""
    from groundstation.localization.fix import Fix
    from groundstation.runtime.flight_loop import tile_localizer
    from sim_bridge.config import sim_config_from_scenario
    from sim_bridge.inprocess_link import LockstepEmulator

    tile = tile_localizer(setup.localizer())
    read = [0]
    # A "before" tree may be older than `Fix.tiles_read`.
    read_tile: dict[str, Any] = (
        {"tiles_read": ((0, 0),)} if "tiles_read" in {f.name for f in dataclasses.fields(Fix)}
        else {"tile": (0, 0), "tiles_seen": 1})

    async def run() -> tuple[list[dict[str, Any]], float, float]:
        scenario = setup.scenario
        async with LockstepEmulator(scenario, sim_config_from_scenario(scenario)) as emu:
            def localize(frame: Any, telemetry: Any) -> Any:
                if not tiles:
                    pose = emu.sim.pose
                    return Fix(pose.x_m, pose.y_m, pose.yaw_rad, pose.z_m, 1.0, **read_tile)
                read[0] += 1
                if (kept is not None and read[0] % DETECTOR_EVERY == 0
                        and len(kept) < DETECTOR_FRAMES):
                    kept.append((frame, telemetry))
                return tile(frame, telemetry)

            return await fly(setup, emu.link, emu.clock, localize, folder, inline=True)

    return figures(*asyncio.run(run()))


def detector_alone_ms(setup: Any, kept: list[tuple[Any, Any]]) -> float:
    """`Localizer.locate` (as the runtime calls it) on the kept frames, nothing else running:
    the p50 of each frame's best of three."""
    from groundstation.runtime.flight_loop import tile_localizer

    locate = tile_localizer(setup.localizer())
    for frame, _ in kept:
        _ = frame.image  # decoded (if it is a JPEG) outside the timing: the detector's alone
    best_ms = []
    for frame, telemetry in kept:
        runs = []
        for _ in range(3):
            began = time.perf_counter()
            locate(frame, telemetry)
            runs.append((time.perf_counter() - began) * 1000.0)
        best_ms.append(min(runs))
    return statistics.median(best_ms)


Tick = Literal["camera", "deadline"]


def measure(tree: Path, tick: Tick | None) -> dict[str, Any]:
    """Every figure of one side (imports the packages first on sys.path: the tree's), with
    `[runtime] tick` set to `tick` unless None."""
    import cv2

    from groundstation.runtime.setup import load_setup

    setup = load_setup(SCENARIO)
    if tick is not None:
        setup = dataclasses.replace(setup, runtime=dataclasses.replace(setup.runtime, tick=tick))
    kept: list[tuple[Any, Any]] = []
    with tempfile.TemporaryDirectory() as temp:
        folder = Path(temp)
        cv2.setNumThreads(opencv_threads(fast=False))
        real = realtime(setup, tree, folder)
        cv2.setNumThreads(opencv_threads(fast=True))
        tiles = lockstep(setup, folder, tiles=True, kept=kept)
        truth = lockstep(setup, folder, tiles=False)
    cv2.setNumThreads(1)  # the detector alone, on one thread as in a real-time worker
    return {"realtime": real, "lockstep": tiles, "lockstep_truth": truth,
            "detector_ms": detector_alone_ms(setup, kept)}


def opencv_threads(*, fast: bool) -> int:
    """OpenCV's threads as the tree's `groundstation fly` (or `fly --fast`) sets them; one in
    a tree from before `fly.opencv_threads`."""
    from groundstation.commands import fly

    chosen: Any = getattr(fly, "opencv_threads", None)
    return int(chosen(fast=fast)) if chosen is not None else 1


def run_side(tree: Path, tick: Tick | None = None) -> dict[str, Any]:
    command = [sys.executable, __file__, "--worker", str(tree),
               *(["--tick", tick] if tick else [])]
    done = subprocess.run(command, check=True, capture_output=True, text=True, cwd=tree)
    side: dict[str, Any] = json.loads(done.stdout.splitlines()[-1])
    return side


def revision_tree(revision: str, into: Path) -> Path:
    """`revision`'s `groundstation` and `sim_bridge`, plus this repo's bench and tests."""
    archive = subprocess.run(["git", "archive", revision, "groundstation", "sim_bridge"],
                             cwd=ROOT, check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    for helper in ("bench", "tests"):
        (into / helper).symlink_to(ROOT / helper)
    return into


ROWS: tuple[tuple[str, str, Callable[[dict[str, Any]], float]], ...] = (
    ("latency p99, capture->command", "ms", lambda s: s["realtime"]["latency_p99_ms"]),
    ("tick compute p50", "ms", lambda s: s["realtime"]["compute_p50_ms"]),
    ("tick compute p99", "ms", lambda s: s["realtime"]["compute_p99_ms"]),
    ("localize a frame p50, worker", "ms", lambda s: s["realtime"]["locate_p50_ms"]),
    ("  the detector alone p50", "ms", lambda s: s["detector_ms"]),
    ("  worker / detector alone", "x",
     lambda s: s["realtime"]["locate_p50_ms"] / s["detector_ms"]),
    ("CPU, share of one core", "", lambda s: s["realtime"]["cpu_share"]),
    ("tick lateness p99", "ms", lambda s: s["realtime"]["lateness_p99_ms"]),
    ("overruns per 1,000 ticks", "", lambda s: s["realtime"]["overruns_per_1000"]),
    ("lockstep speed-up, tiles", "x", lambda s: s["lockstep"]["speed_up"]),
    ("lockstep speed-up, truth-fed", "x", lambda s: s["lockstep_truth"]["speed_up"]),
)


SIDES = ("before", "after", "camera")


def report(runs: dict[str, list[dict[str, Any]]], revision: str) -> None:
    """The median of each figure over the rounds, per side, and after / before."""
    outcomes = {name: "/".join(run[k]["outcome"] for run in side
                               for k in ("realtime", "lockstep", "lockstep_truth"))
                for name, side in runs.items()}
    print(f"default room, real time with tiles unless said (before = {revision}; "
          f"{len(runs['before'])} round(s), medians; outcomes real time/lockstep/truth-fed "
          f"per round: {'; '.join(f'{n} {o}' for n, o in outcomes.items())})")
    print(f"  {'figure':<32}{'before':>12}{'after':>12}{'camera':>12}{'a/b':>7}{'c/b':>7}")
    for label, unit, get in ROWS:
        b, a, c = (statistics.median(get(run) for run in runs[n]) for n in SIDES)
        ratios = "".join(f"{x / b:7.2f}" if b else f"{'n/a':>7}" for x in (a, c))
        print(f"  {label:<32}{b:>10.3f}{unit:<2}{a:>10.3f}{unit:<2}{c:>10.3f}{unit:<2}{ratios}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, help="tree with the packages to compare against")
    parser.add_argument("--before-rev", default="8c5afa0", help="commit to compare against")
    parser.add_argument("--rounds", type=int, default=1, help="times each side is flown")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--tick", choices=("camera", "deadline"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        sys.path.insert(0, str(args.worker))
        print(json.dumps(measure(args.worker, args.tick)))
        return 0
    runs: dict[str, list[dict[str, Any]]] = {name: [] for name in SIDES}
    with tempfile.TemporaryDirectory() as scratch:
        before = args.before or revision_tree(args.before_rev, Path(scratch))
        for _ in range(args.rounds):  # interleaved: each side meets the same load
            runs["before"].append(run_side(before))
            runs["after"].append(run_side(ROOT))
            runs["camera"].append(run_side(ROOT, "camera"))
    report(runs, args.before_rev if args.before is None else str(args.before))
    return 0


if __name__ == "__main__":
    sys.exit(main())
