"""Finding 8 of issue 11 (the tick half), in real time: a re-planning flight
(`fig10_partly_unknown`, several re-plans around sensed obstacles) designs its plans in a
worker thread, so no tick carries a planner's run and the tick lateness p99 stays under
10 ms."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from groundstation.cli import main
from groundstation.runtime.flight_log import read_flight_log
from tests.support.paths import CONFIGS

pytestmark = pytest.mark.realtime


def test_a_re_planning_flight_keeps_the_planner_off_the_tick(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "flight"
    assert main(["fly", "--json", "--scenario", str(CONFIGS / "fig10_partly_unknown.toml"),
                 "--out", str(out)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["collisions"] == 0 and summary["replans"] >= 2, summary["outcome"]
    records = list(read_flight_log(out / "flight.jsonl"))
    paths = [r for r in records if r["kind"] == "path"]
    ticks = [r for r in records if r["kind"] == "tick"]
    compute_ms = np.array([t["timing"]["compute_ms"] for t in ticks])
    lateness_ms = np.array([t["timing"]["lateness_ms"] for t in ticks])
    slowest_plan_ms = max(p["plan_ms"] for p in paths)
    print(f"plans up to {slowest_plan_ms:.1f} ms; tick compute max {compute_ms.max():.1f} ms; "
          f"lateness p99 {np.percentile(lateness_ms, 99):.2f} ms")
    # The planner's runs are not in any tick (before: the slowest tick carried the slowest
    # plan), and the ticks keep their deadlines. (Since issue 18 this room's slowest plan
    # takes 10-16 ms, a tick's work up to about 8.)
    assert slowest_plan_ms > 5.0 and compute_ms.max() < slowest_plan_ms
    assert float(np.percentile(lateness_ms, 99)) < 10.0
