"""`groundstation paper --quick`: every figure written, every claim's outcome as documented.

One run (about a minute: a real-time flight through the MAVLink link, a lockstep flight and
the planner in six rooms) shared by the checks; the margins are compared with a separate
`groundstation tune --json`, in-process.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from groundstation import cli
from groundstation.paper.claims import Claim
from groundstation.paper.emulator_response import FLIGHT_FOLDER
from groundstation.paper.report import markdown
from groundstation.runtime.flight_log import read_flight_log

# The one claim of the paper ours does not bear out, and why (docs/paper.md): with start,
# obstacle and goal exactly collinear, MPFM alone stalls as PFM does; the global layer leads
# around.
NOT_BORNE_OUT = {"fig7_mpfm_alone"}


def _json_of(capsys: pytest.CaptureFixture[str], *argv: str) -> Any:
    assert cli.main(list(argv)) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("paper")
    assert cli.main(["paper", "--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "results.json").read_text())


@pytest.mark.realtime
def test_every_figure_and_the_report_are_written(results: tuple[Path, dict[str, Any]]) -> None:
    out, found = results
    for name in found["figures"]:
        assert (out / name).stat().st_size > 10_000, name
    report = (out / "report.md").read_text()
    for claim in found["claims"]:
        assert claim["figure"] in found["figures"]
        assert claim["claim"] in report


@pytest.mark.realtime
def test_each_claim_comes_out_as_documented(results: tuple[Path, dict[str, Any]]) -> None:
    claims = {c["key"]: c for c in results[1]["claims"]}
    assert claims["fig6_pfm_fails"]["measure"].startswith("PFM: stall")
    assert claims["fig6_mpfm_reaches"]["measure"].startswith("MPFM: reached")
    # Fig. 10's room has two unknown obstacles on the direct route: two re-plans.
    assert claims["fig10_first_plan_collides"]["measure"].startswith("2 unknown")
    assert claims["fig10_replans"]["measure"].startswith("2 re-plan(s)")
    assert {k for k, c in claims.items() if not c["holds"]} == NOT_BORNE_OUT


@pytest.mark.realtime
def test_the_emulator_was_stepped_through_the_real_link(results: tuple[Path, dict[str, Any]]
                                                        ) -> None:
    out, found = results
    claim = next(c for c in found["claims"] if c["key"] == "eq1_emulator")
    assert claim["holds"], claim["measure"]
    flight = out / FLIGHT_FOLDER
    header = next(iter(read_flight_log(flight / "flight.jsonl")))
    assert (header["link"], header["mode"]) == ("sim://", "realtime")
    # The steps went out as MAVLink sticks over UDP: the .tlog holds the frames sent.
    tlog = mavutil.mavlink_connection(str(flight / "flight.tlog"))
    sticks = 0
    while tlog.recv_match(type="MANUAL_CONTROL") is not None:
        sticks += 1
    tlog.close()
    assert sticks > 100


@pytest.mark.realtime
def test_margins_are_tunes_within_one_percent(results: tuple[Path, dict[str, Any]],
                                              capsys: pytest.CaptureFixture[str]) -> None:
    margins = dict(results[1]["margins"])
    latency_ms = margins.pop("latency_ms")
    tune = _json_of(capsys, "tune", "--json", "--latency-ms", f"{latency_ms:.3f}")
    for axis, figures in margins.items():
        for key in ("phase_margin_deg", "gain_margin", "crossover_rad_s"):
            assert figures[key] == pytest.approx(tune[axis][key], rel=0.01), (axis, key)


def test_the_report_marks_a_claim_that_does_not_hold() -> None:
    claims = [Claim("a", "it reaches", "a.png", "reached", True),
              Claim("b", "it also reaches", "b.png", "stall", False)]
    text = markdown(claims, ["a.png", "b.png"])
    assert "| it reaches | [a.png](a.png) | reached | yes |" in text
    assert "| it also reaches | [b.png](b.png) | stall | **no** |" in text
    assert "![b.png](b.png)" in text


def test_an_out_that_is_a_file_is_refused(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "taken"
    taken.write_text("")
    assert cli.main(["paper", "--out", str(taken)]) == 2
    assert "--out" in capsys.readouterr().err
