"""Start-up and lockstep: what a user waits for before and during `groundstation fly --fast`.

Prints, from one run, each figure the median of `--repeats` fresh processes, interleaved so
that load from elsewhere on the machine falls on every figure alike:
- `groundstation --help` wall time beside `python -c pass` (the interpreter's own start);
- `groundstation fly --fast` wall time, default room (configs/fig14_room.toml), the whole
  process: imports, the zenoh session, the flight, the log and the plot;
- the lockstep speed-up of that flight: simulated flight time over the wall time of the
  command with its imports already paid (what the lockstep clock and the emulator cost).
With `--before DIR` (a copy of an earlier checkout) every figure also for DIR, in the same
run, imported from there through PYTHONPATH.

Usage: python bench/bench_startup.py [--repeats R] [--before DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import duration

CHECKOUT = Path(__file__).resolve().parent.parent
# One `fly --fast` in this process with the command's and the emulator's imports done first:
# prints the summary's flight time and the wall seconds of the command itself.
IN_PROCESS_FLY = """
import contextlib, io, json, sys, time
from groundstation import cli
import groundstation.commands.fly, sim_bridge.config, sim_bridge.inprocess_link
out = io.StringIO()
start = time.perf_counter()
with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
    cli.main(["fly", "--fast", "--json", "--out", sys.argv[1]])
wall_s = time.perf_counter() - start
print(json.dumps({"sim_s": json.loads(out.getvalue())["flight_time_s"], "wall_s": wall_s}))
"""


def _run(argv: list[str], tree: Path | None) -> tuple[float, str]:
    """Wall seconds and stdout of one process run in `tree` (this checkout when None), which
    also comes first on PYTHONPATH (`-m` and `-c` put the working directory first anyway)."""
    env = dict(os.environ)
    folder = tree or CHECKOUT
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(folder), env.get("PYTHONPATH"))))
    start = time.perf_counter()
    done = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=folder,
                          check=True, timeout=600)
    return time.perf_counter() - start, done.stdout


def _figures(tree: Path | None, folder: Path, k: int) -> dict[str, float]:
    py = sys.executable
    pass_s, _ = _run([py, "-c", "pass"], tree)
    help_s, _ = _run([py, "-m", "groundstation.cli", "--help"], tree)
    fly_s, _ = _run([py, "-m", "groundstation.cli", "fly", "--fast", "--json",
                     "--out", str(folder / f"cli-{k}")], tree)
    _, printed = _run([py, "-c", IN_PROCESS_FLY, str(folder / f"inproc-{k}")], tree)
    flight = json.loads(printed)
    return {"pass": pass_s, "help": help_s, "fly": fly_s,
            "speed-up": flight["sim_s"] / flight["wall_s"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--before", type=Path, metavar="DIR",
                        help="an earlier checkout to measure beside this one")
    args = parser.parse_args()
    trees: dict[str, Path | None] = {"now": None}
    if args.before is not None:
        trees = {"before": args.before.resolve(), **trees}
    samples: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            for name, tree in trees.items():
                samples[name].append(_figures(tree, Path(tmp) / name, k))
    print(f"median of {args.repeats} fresh processes each, interleaved")
    print(f"{'':<44}" + "".join(f"{name:>14}" for name in trees))
    rows = (("python -c pass", "pass"), ("groundstation --help", "help"),
            ("groundstation fly --fast (whole process)", "fly"))
    for label, key in rows:
        medians = [statistics.median(s[key] for s in samples[name]) for name in trees]
        print(f"{label:<44}" + "".join(f"{duration(m):>14}" for m in medians))
    ratios = [statistics.median(s["help"] / s["pass"] for s in samples[name]) for name in trees]
    print(f"{'--help / python -c pass':<44}" + "".join(f"{r:>12.2f} x" for r in ratios))
    speed = [statistics.median(s["speed-up"] for s in samples[name]) for name in trees]
    print(f"{'lockstep speed-up (sim s / wall s)':<44}" + "".join(f"{v:>12.1f} x" for v in speed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
