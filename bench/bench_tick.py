"""The tick's own compute, before and after: `FlightCore.step` per call, and the records.

One lockstep flight of the default room (configs/fig14_room.toml, fixes fed from the
emulator's truth) is flown once here and every `TickInputs` the core got is kept. Then each
side replays those same inputs into a fresh `FlightCore`, several times, in a subprocess
with its own tree first on sys.path ("before": `git archive REV groundstation`, default
8c5afa0, unpacked into a temporary folder; "after": this checkout), timing per tick:

- `core.step`: all ticks, and the ticks without a plan designed on them (a plan or re-plan
  runs on the tick in lockstep, beside it in real time);
- the records: the flight log's tick record built and written (`FlightLogWriter`, one flush
  a tick as the runtime does), the same with the MCAP mirror `groundstation fly` writes
  (`MirroredLogWriter`), and the bus's state payload built.

Each figure is a percentile over the ticks of each tick's fastest run (the runs repeat the
same work; what one takes longer is load from elsewhere on the machine).

Both sides must compute the same flight: each prints a digest of every tick record (timing
left out) and of every command, bit for bit; the bench fails when they differ.

Usage: python bench/bench_tick.py [--before REV] [--repeat N]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "configs" / "fig14_room.toml"


def record_inputs(into: Path) -> None:
    """Fly once in lockstep and pickle the core's start time and every tick's inputs."""
    sys.path.insert(0, str(ROOT))
    from bench.bench_runtime import lockstep
    from groundstation.flight.core import FlightCore
    from groundstation.flight.tick_io import TickInputs, TickOutput
    from groundstation.runtime.setup import load_setup

    kept: list[TickInputs] = []
    starts: list[float] = []
    step = FlightCore.step

    def keeping(core: FlightCore, inputs: TickInputs) -> TickOutput:
        if not kept:
            starts.append(core.start_s)
        kept.append(inputs)
        return step(core, inputs)

    FlightCore.step = keeping  # type: ignore[method-assign, assignment]
    try:
        with tempfile.TemporaryDirectory() as folder:
            lockstep(load_setup(SCENARIO), Path(folder), tiles=False)
    finally:
        FlightCore.step = step  # type: ignore[method-assign]
    into.write_bytes(pickle.dumps((starts[0], kept)))


def replay(inputs_file: Path, repeat: int) -> dict[str, Any]:
    """The worker: the kept inputs through fresh cores of the tree first on sys.path."""
    from groundstation.bus import schema
    from groundstation.flight.core import FlightCore
    from groundstation.runtime.flight_log import FlightLogWriter
    from groundstation.runtime.mcap_log import MirroredLogWriter
    from groundstation.runtime.records import tick_record
    from groundstation.runtime.setup import load_setup
    from groundstation.runtime.tick_stats import TickStats

    setup = load_setup(SCENARIO)
    start_s, inputs = pickle.loads(inputs_file.read_bytes())
    runs: list[list[tuple[float, ...]]] = []  # per run, per tick: step, record, mirrored, state
    plain: list[bool] = []  # per tick: no new path designed on it
    digest = hashlib.sha256()
    with tempfile.TemporaryDirectory() as folder:
        for run in range(repeat):
            core = FlightCore(setup.scenario, setup.runtime, setup.control, setup.plant,
                              setup.planner, start_s=start_s)
            stats = TickStats()
            times: list[tuple[float, ...]] = []
            base = Path(folder) / f"flight-{run}"
            with FlightLogWriter(base.with_suffix(".jsonl")) as writer, MirroredLogWriter(
                    base.with_suffix(".mirrored.jsonl"), base.with_suffix(".mcap")) as mirror:
                for tick in inputs:
                    began = time.perf_counter()
                    out = core.step(tick)
                    stepped = time.perf_counter()
                    stats.add((stepped - began) * 1000.0, None, overruns=0)
                    record = tick_record(out)
                    writer.append({**record, "timing": {"compute_ms": 0.0}}, time.monotonic())
                    writer.flush(time.monotonic())
                    recorded = time.perf_counter()
                    mirror.append({**tick_record(out), "timing": {"compute_ms": 0.0}},
                                  time.monotonic())
                    mirror.flush(time.monotonic())
                    mirrored = time.perf_counter()
                    schema.state_payload(schema.state_report(
                        out.snapshot, vehicle="drone1", unix_time_s=0.0, link_connected=True,
                        figures=stats.figures()))
                    times.append(((stepped - began) * 1000.0, (recorded - stepped) * 1000.0,
                                  (mirrored - recorded) * 1000.0,
                                  (time.perf_counter() - mirrored) * 1000.0))
                    if run == 0:
                        plain.append(not out.path_changed)
                        digest.update(repr((record, out.command)).encode())
            runs.append(times)
    # Each tick's best of the runs: the same work every run, so what is above it is load.
    best = [tuple(map(min, zip(*ticks, strict=True))) for ticks in zip(*runs, strict=True)]
    return {"step_ms": [b[0] for b in best],
            "plain_ms": [b[0] for b, p in zip(best, plain, strict=True) if p],
            "record_ms": [b[1] for b in best], "mirrored_ms": [b[2] for b in best],
            "state_ms": [b[3] for b in best],
            "ticks": len(inputs), "digest": digest.hexdigest()}


def run_side(tree: Path, inputs_file: Path, repeat: int) -> dict[str, Any]:
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(tree),
                           "--inputs", str(inputs_file), "--repeat", str(repeat)],
                          check=True, capture_output=True, text=True, cwd=ROOT)
    result: dict[str, Any] = json.loads(done.stdout.splitlines()[-1])
    return result


def revision_tree(revision: str, into: Path) -> Path:
    into.mkdir()
    archive = subprocess.run(["git", "archive", revision, "groundstation"], cwd=ROOT,
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def report(before: dict[str, Any], after: dict[str, Any], revision: str) -> None:
    from bench.timing import percentiles

    print(f"tick compute of one lockstep flight ({after['ticks']} ticks, truth-fed), "
          f"per call, before = {revision}, after = this checkout")
    print(f"  {'figure':<34}{'before':>10}{'after':>10}{'ratio':>8}")
    for label, key in (("core.step", "step_ms"), ("core.step, no plan on the tick", "plain_ms"),
                       ("tick record built and written", "record_ms"),
                       ("the same, MCAP mirror too", "mirrored_ms"),
                       ("state payload built", "state_ms")):
        for q, (b, a) in zip((50, 99), zip(percentiles(before[key], (50, 99)),
                                           percentiles(after[key], (50, 99)), strict=True),
                             strict=True):
            print(f"  {label + f' p{q}':<34}{b:>8.3f}ms{a:>8.3f}ms{a / b:>8.2f}")
    same = before["digest"] == after["digest"]
    print(f"  tick records and commands bit for bit: {'the same' if same else 'DIFFERENT'}")
    if not same:
        raise SystemExit(1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default="8c5afa0", help="the revision to compare with")
    parser.add_argument("--repeat", type=int, default=5, help="replays of the flight per side")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--inputs", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker is not None:
        sys.path.insert(0, str(args.worker))
        print(json.dumps(replay(args.inputs, args.repeat)))
        return
    sys.path.insert(0, str(ROOT))
    with tempfile.TemporaryDirectory() as temp:
        inputs_file = Path(temp) / "inputs.pickle"
        record_inputs(inputs_file)
        before_tree = revision_tree(args.before, Path(temp) / "before")
        before = run_side(before_tree, inputs_file, args.repeat)
        after = run_side(ROOT, inputs_file, args.repeat)
    report(before, after, args.before)


if __name__ == "__main__":
    main()
