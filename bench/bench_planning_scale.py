"""Planning in big rooms (issue 18): outcome, first plan, each re-plan, path length, memory.

    python bench/bench_planning_scale.py [--sizes 3.5 7 14 28 56] [--seeds 5] [--repeat 3]
                                         [--before DIR]

Seeded random rooms (`tests/planning/random_rooms.py`: boxes 0.3-0.8 m, >= 0.7 m apart, 20 %
unknown, start and goal in opposite corners, the default 0.25 m margin) are flown as
`groundstation plan` does (`navigate`, mpfm+global). Each plan of the run is then timed on
its own: the first over the initially known boxes, each re-plan from where it started over
the boxes known by then, repairing the plan it replaced (`plan_path(previous=...)`) when the
planner measured can; each time is the best of `--repeat` calls, so that a moment of load
from elsewhere is not taken for the planner's cost. Memory is the tracemalloc peak of the
first plan (traced in a second, untimed call: tracing slows every allocation).

"before" is the planner of commit `--before-rev` (default 733a6f1, the last before issue 18's
changes), measured in the same run: `git archive REV groundstation` unpacked into a temporary
directory (or `--before DIR`, a tree holding a `groundstation` package) and run by this script
in a subprocess with that tree first on sys.path. `--only-before`/`--only-after` skip a side.
"""

from __future__ import annotations

import argparse
import inspect
import json
import statistics
import subprocess
import sys
import tempfile
import tracemalloc
from functools import partial
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def measure(side_m: float, seed: int, repeat: int) -> dict[str, Any]:
    """One random room flown and each of its plans timed, the best of `repeat` calls each
    (imports the planner on sys.path)."""
    from bench.timing import best_s
    from groundstation.planning.params import PlannerParams
    from groundstation.planning.planner import plan_path
    from groundstation.planning.replanning import navigate
    from tests.planning.random_rooms import SENSING_RANGE_M, random_room

    rr = random_room(side_m, seed)
    params = PlannerParams()
    navigation = navigate(rr.room, rr.known, rr.unknown, rr.start, rr.goal, params,
                          SENSING_RANGE_M)
    first = plan_path(rr.room, rr.known, rr.start, rr.goal, params)
    [first_s] = best_s([partial(plan_path, rr.room, rr.known, rr.start, rr.goal, params)],
                       repeat)
    tracemalloc.start()
    plan_path(rr.room, rr.known, rr.start, rr.goal, params)
    peak_mb = tracemalloc.get_traced_memory()[1] / 1e6
    tracemalloc.stop()
    # Re-plan k starts at replan_points[k]; the boxes known then are those sensed from the
    # flown path up to there (navigate senses at every flown point, and at the start). A
    # planner that can repair the plan it replaces (`previous`) is handed plan k.
    repairs = "previous" in inspect.signature(plan_path).parameters
    replan_ms, index = [], 0
    for k, point in enumerate(navigation.replan_points):
        index = navigation.path.index(point, index)
        seen = [o for o in rr.unknown
                if min(o.distance_m(p) for p in navigation.path[:index + 1]) <= SENSING_RANGE_M]
        extra = {"previous": navigation.plans[k]} if repairs else {}
        [replan_s] = best_s([partial(plan_path, rr.room, [*rr.known, *seen], point, rr.goal,
                                     params, **extra)], repeat)
        replan_ms.append(1e3 * replan_s)
    return {"side_m": side_m, "seed": seed, "obstacles": len(rr.known) + len(rr.unknown),
            "outcome": navigation.outcome, "first_outcome": first.outcome,
            "replans": navigation.replans, "first_ms": 1e3 * first_s, "replan_ms": replan_ms,
            "length_m": navigation.path_length_m, "peak_mb": peak_mb}


def run_side(tree: Path, sizes: list[float], seeds: int, repeat: int) -> list[dict[str, Any]]:
    """`measure` over the rooms, in a subprocess whose planner is the one under `tree`."""
    command = [sys.executable, __file__, "--worker", str(tree), "--seeds", str(seeds),
               "--repeat", str(repeat), "--sizes", *map(str, sizes)]
    done = subprocess.run(command, check=True, capture_output=True, text=True, cwd=tree)
    rows: list[dict[str, Any]] = json.loads(done.stdout)
    return rows


def revision_tree(revision: str, into: Path) -> Path:
    """`revision`'s `groundstation` package, plus this repo's bench and tests helpers."""
    archive = subprocess.run(["git", "archive", revision, "groundstation"], cwd=ROOT,
                             check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    for helper in ("bench", "tests"):
        (into / helper).symlink_to(ROOT / helper)
    return into


def _summary(rows: list[dict[str, Any]]) -> dict[str, str]:
    outcomes = sorted({r["outcome"] for r in rows})
    replans = [ms for r in rows for ms in r["replan_ms"]]
    return {
        "outcome": "/".join(outcomes) + f" ({sum(r['outcome'] == 'reached' for r in rows)}"
                   f"/{len(rows)})",
        "replans": f"{min(r['replans'] for r in rows)}-{max(r['replans'] for r in rows)}",
        "first": f"{statistics.median(r['first_ms'] for r in rows):.0f}"
                 f" (max {max(r['first_ms'] for r in rows):.0f})",
        "replan": (f"{statistics.median(replans):.0f} (max {max(replans):.0f})"
                   if replans else "-"),
        "length": f"{statistics.mean(r['length_m'] for r in rows):.2f}",
        "mb": f"{max(r['peak_mb'] for r in rows):.1f}",
    }


def report(before: list[dict[str, Any]], after: list[dict[str, Any]]) -> None:
    print("room  boxes  side    outcome (reached)  re-plans  first plan ms (med, max)  "
          "re-plan ms (med, max)  path m (mean)  peak MB")
    for side in sorted({r["side_m"] for r in before + after}):
        for name, rows in (("before", before), ("after", after)):
            mine = [r for r in rows if r["side_m"] == side]
            if mine:
                s = _summary(mine)
                print(f"{side:>4g}  {mine[0]['obstacles']:>5}  {name:<6}  {s['outcome']:<17}  "
                      f"{s['replans']:>8}  {s['first']:>24}  {s['replan']:>21}  "
                      f"{s['length']:>13}  {s['mb']:>7}")
    pairs = [(b, a) for b in before for a in after
             if (b["side_m"], b["seed"]) == (a["side_m"], a["seed"])]
    if pairs:
        same = sum(b["outcome"] == a["outcome"] for b, a in pairs)
        longer = max((a["length_m"] / b["length_m"] - 1.0 for b, a in pairs
                      if b["outcome"] == a["outcome"] == "reached"), default=0.0)
        print(f"\nsame outcome in {same}/{len(pairs)} rooms; longest path change "
              f"{100 * longer:+.1f} % of the before path")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=[3.5, 7.0, 14.0, 28.0, 56.0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeat", type=int, default=3, help="calls per timed plan (best)")
    parser.add_argument("--before", type=Path, help="tree with the planner to compare against")
    parser.add_argument("--before-rev", default="733a6f1", help="commit to compare against")
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    side = parser.add_mutually_exclusive_group()
    side.add_argument("--only-before", action="store_true")
    side.add_argument("--only-after", action="store_true")
    args = parser.parse_args()
    if args.worker:
        sys.path.insert(0, str(args.worker))
        print(json.dumps([measure(s, seed, args.repeat) for s in args.sizes
                          for seed in range(args.seeds)]))
        return
    after = [] if args.only_before else run_side(ROOT, args.sizes, args.seeds, args.repeat)
    before: list[dict[str, Any]] = []
    if not args.only_after:
        with tempfile.TemporaryDirectory() as scratch:
            tree = args.before or revision_tree(args.before_rev, Path(scratch))
            before = run_side(tree, args.sizes, args.seeds, args.repeat)
    report(before, after)


if __name__ == "__main__":
    main()
