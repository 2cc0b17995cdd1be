"""The flight summary, computed from the flight log's records alone.

`groundstation fly` prints the summary of the log it has just written and `groundstation
replay` the summary of any log, both with `summarize`, so the two always agree.

- path errors (`path_error_*`): the follower's path error L (eq. 7: the estimated position's
  distance from the designed path) over the ticks of the `follow` phase;
- true path errors (`true_path_error_*`): the emulator's true positions (the `truth` records,
  only when the emulator is the link) against the path in force at each instant, over the
  same phase, with the same distance (to the whole designed path);
- `collisions`: the emulator's count (truth), None without an emulator;
- tick figures: nearest-rank percentiles (`tick_stats.percentile`) of the per-tick timing.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from groundstation.control.polyline import Polyline
from groundstation.runtime.tick_stats import percentile

SUMMARY_KEYS = (
    "reached", "outcome", "flight_time_s", "replans", "path_error_rms_m", "path_error_max_m",
    "true_path_error_rms_m", "true_path_error_max_m", "collisions", "ticks", "overruns",
    "tick_compute_ms_p50", "tick_compute_ms_p99", "latency_ms_p99", "log", "plot",
)


def _rms_max(errors: Sequence[float]) -> tuple[float | None, float | None]:
    if not errors:
        return None, None
    values = np.asarray(errors, dtype=float)
    return float(np.sqrt(np.mean(values**2))), float(values.max())


def _round(value: float | None, digits: int) -> float | None:
    return None if value is None or not math.isfinite(value) else round(value, digits)


def true_path_errors(records: Sequence[Mapping[str, Any]]) -> list[float]:
    """Distances of the `truth` positions to the path in force, during the `follow` phase."""
    ticks = [(r["t_s"], r["phase"]) for r in records if r["kind"] == "tick"]
    paths = [(r["t_s"], Polyline([tuple(p) for p in r["waypoints"]]))
             for r in records if r["kind"] == "path"]
    truth = [r for r in records if r["kind"] == "truth"]
    if not ticks or not paths or not truth:
        return []
    tick_times = [t for t, _ in ticks]
    path_times = [t for t, _ in paths]
    errors = []
    for sample in truth:
        t = sample["t_s"]
        tick = bisect.bisect_right(tick_times, t) - 1
        path = bisect.bisect_right(path_times, t) - 1
        if tick < 0 or path < 0 or ticks[tick][1] != "follow":
            continue
        point = np.array([[sample["x_m"], sample["y_m"]]])
        errors.append(float(paths[path][1].distances_m(point)[0]))
    return errors


def summarize(records: Iterable[Mapping[str, Any]], *, log: str,
              plot: str | None) -> dict[str, Any]:
    """The summary of one flight log (`SUMMARY_KEYS`, in that order)."""
    records = list(records)
    ticks = [r for r in records if r["kind"] == "tick"]
    end = next((r for r in reversed(records) if r["kind"] == "end"), None)
    score = next((r for r in reversed(records) if r["kind"] == "truth_score"), None)
    estimated = [t["follower"]["path_error_m"] for t in ticks
                 if t["phase"] == "follow" and t.get("follower")
                 and t["follower"]["path_error_m"] is not None]
    rms, worst = _rms_max(estimated)
    true_rms, true_worst = _rms_max(true_path_errors(records))
    compute = sorted(t["timing"]["compute_ms"] for t in ticks)
    latency = sorted(t["timing"]["latency_ms"] for t in ticks
                     if t["timing"]["latency_ms"] is not None)
    takeoff_s = end["takeoff_t_s"] if end is not None else None
    landed_s = end["landed_t_s"] if end is not None else None
    if landed_s is None and ticks:
        landed_s = ticks[-1]["t_s"]
    flight_s = None if takeoff_s is None or landed_s is None else landed_s - takeoff_s
    summary = {
        "reached": bool(end["reached"]) if end is not None else False,
        "outcome": (end["outcome"] or "interrupted") if end is not None else "interrupted",
        "flight_time_s": _round(flight_s, 3),
        "replans": int(end["replans"]) if end is not None else 0,
        "path_error_rms_m": _round(rms, 4),
        "path_error_max_m": _round(worst, 4),
        "true_path_error_rms_m": _round(true_rms, 4),
        "true_path_error_max_m": _round(true_worst, 4),
        "collisions": None if score is None else int(score["collisions"]),
        "ticks": len(ticks),
        "overruns": sum(1 for t in ticks if t["timing"]["overrun"]),
        "tick_compute_ms_p50": _round(percentile(compute, 50), 3),
        "tick_compute_ms_p99": _round(percentile(compute, 99), 3),
        "latency_ms_p99": _round(percentile(latency, 99), 3),
        "log": log,
        "plot": plot,
    }
    return {key: summary[key] for key in SUMMARY_KEYS}


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary for people, a few lines."""

    def m(value: object) -> str:
        return "n/a" if value is None else f"{float(value) * 100:.1f} cm"  # type: ignore[arg-type]

    def num(value: object, unit: str) -> str:
        return "n/a" if value is None else f"{value}{unit}"

    s = summary
    lines = [
        f"outcome: {s['outcome']} (goal {'reached' if s['reached'] else 'not reached'}), "
        f"flight {num(s['flight_time_s'], ' s')}, {s['replans']} re-plan(s), "
        f"collisions {num(s['collisions'], '')}",
        f"path error (estimate): RMS {m(s['path_error_rms_m'])}, max {m(s['path_error_max_m'])}"
        f"; true: RMS {m(s['true_path_error_rms_m'])}, max {m(s['true_path_error_max_m'])}",
        f"ticks {s['ticks']}, overruns {s['overruns']}, compute p50 "
        f"{num(s['tick_compute_ms_p50'], ' ms')} p99 {num(s['tick_compute_ms_p99'], ' ms')}, "
        f"latency p99 {num(s['latency_ms_p99'], ' ms')}",
        f"log: {s['log']}",
    ]
    if s["plot"] is not None:
        lines.append(f"plot: {s['plot']}")
    return "\n".join(lines)
