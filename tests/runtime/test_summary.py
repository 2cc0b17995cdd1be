"""The summary from records alone: true path errors against the path in force, only while
following; percentiles and counts from the ticks."""

from __future__ import annotations

import math
from typing import Any

import pytest

from groundstation.runtime.summary import SUMMARY_KEYS, format_summary, summarize


def tick(t_s: float, phase: str, error: float | None, compute_ms: float,
         latency_ms: float | None = None, overrun: bool = False) -> dict[str, Any]:
    return {"kind": "tick", "t_s": t_s, "phase": phase,
            "follower": None if error is None else {"path_error_m": error},
            "timing": {"compute_ms": compute_ms, "latency_ms": latency_ms, "overrun": overrun}}


def records() -> list[dict[str, Any]]:
    return [
        {"kind": "header", "t_s": 0.0},
        tick(0.0, "altitude", None, 1.0),
        {"kind": "path", "t_s": 1.0, "waypoints": [[0.0, 0.0], [2.0, 0.0]]},
        tick(1.0, "follow", 0.01, 2.0, 30.0),
        {"kind": "path", "t_s": 2.0, "waypoints": [[1.0, 0.0], [1.0, 2.0]]},
        tick(2.0, "follow", 0.03, 3.0, 50.0, overrun=True),
        tick(3.0, "hover", 0.0, 4.0),
        {"kind": "end", "t_s": 4.0, "outcome": "reached", "reached": True, "replans": 1,
         "takeoff_t_s": 0.5, "landed_t_s": 4.0},
        # Truth: 0.1 m off path 1 at 1.5 s, 0.2 m off path 2 at 2.5 s; ignored before
        # following and after arriving.
        {"kind": "truth", "t_s": 0.5, "x_m": 5.0, "y_m": 5.0},
        {"kind": "truth", "t_s": 1.5, "x_m": 0.5, "y_m": 0.1},
        {"kind": "truth", "t_s": 2.5, "x_m": 1.2, "y_m": 1.0},
        {"kind": "truth", "t_s": 3.5, "x_m": 9.0, "y_m": 9.0},
        {"kind": "truth_score", "t_s": 4.0, "collisions": 0},
    ]


def test_the_summary_of_a_log() -> None:
    summary = summarize(records(), log="f.jsonl", plot=None)
    assert tuple(summary) == SUMMARY_KEYS
    assert summary["outcome"] == "reached" and summary["reached"]
    assert summary["flight_time_s"] == 3.5 and summary["replans"] == 1
    assert summary["path_error_rms_m"] == pytest.approx(math.sqrt((0.01**2 + 0.03**2) / 2),
                                                        abs=1e-4)
    assert summary["path_error_max_m"] == 0.03
    assert summary["true_path_error_rms_m"] == pytest.approx(math.sqrt((0.01 + 0.04) / 2),
                                                             abs=1e-4)
    assert summary["true_path_error_max_m"] == pytest.approx(0.2)
    assert (summary["collisions"], summary["ticks"], summary["overruns"]) == (0, 4, 1)
    assert (summary["tick_compute_ms_p50"], summary["tick_compute_ms_p99"]) == (2.0, 4.0)
    assert summary["latency_ms_p99"] == 50.0
    assert "outcome: reached" in format_summary(summary)


def test_a_log_cut_short_has_no_outcome_and_no_truth() -> None:
    cut = [r for r in records()[:6] if r["kind"] != "truth"]
    summary = summarize(cut, log="f.jsonl", plot="f.png")
    assert (summary["outcome"], summary["reached"]) == ("interrupted", False)
    assert summary["true_path_error_rms_m"] is None and summary["collisions"] is None
    assert "plot: f.png" in format_summary(summary)
