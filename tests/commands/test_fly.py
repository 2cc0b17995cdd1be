"""`groundstation fly` and `groundstation replay` on the command line: the JSON summary, the
flight log record by record, the replayed summary, and the errors a user can make."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from groundstation.cli import main
from groundstation.runtime.summary import SUMMARY_KEYS
from tests.support.paths import CONFIGS
from tests.support.ports import free_udp_port

ISSUE_KEYS = {"reached", "outcome", "flight_time_s", "replans", "path_error_rms_m",
              "path_error_max_m", "true_path_error_rms_m", "true_path_error_max_m",
              "collisions", "ticks", "overruns", "tick_compute_ms_p50", "tick_compute_ms_p99",
              "latency_ms_p99", "log", "plot"}


@pytest.mark.realtime
def test_fly_fast_then_replay_reproduce_one_summary(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "flight"
    assert main(["fly", "--fast", "--no-zenoh", "--json", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    summary = json.loads(printed.out)
    assert set(summary) == ISSUE_KEYS and tuple(summary) == SUMMARY_KEYS
    assert summary["reached"] and summary["collisions"] == 0 and summary["replans"] >= 1
    assert summary["log"] == str(out / "flight.jsonl")
    assert summary["plot"] == str(out / "flight.png")
    assert "follow" in printed.err  # the status line
    # The log parses record by record; it opens with a header and ends with the summary.
    lines = (out / "flight.jsonl").read_text().splitlines()
    records = [json.loads(line) for line in lines]
    kinds = [r["kind"] for r in records]
    assert kinds[0] == "header" and kinds[-1] == "summary"
    assert {"tick", "path", "obstacles", "event", "end", "truth", "truth_score"} <= set(kinds)
    assert kinds.count("tick") == summary["ticks"]
    assert {k: v for k, v in records[-1].items() if k not in ("kind", "t_s")} == summary
    png = (out / "flight.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 20_000

    (out / "flight.png").unlink()
    assert main(["replay", str(out / "flight.jsonl"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == summary
    assert (out / "flight.png").read_bytes()[:8] == png[:8]
    assert main(["replay", str(out / "flight.jsonl"), "--png", str(tmp_path / "again.png")]) == 0
    text = capsys.readouterr().out
    assert "outcome: reached" in text and str(tmp_path / "again.png") in text


@pytest.mark.parametrize(("uri", "message"), [
    ("mavlink+udp://127.0.0.1:{port}?mode=connect", "no MAVLink vehicle heard within 1 s"),
    ("ardrone://127.0.0.1?port_base={base}", "error: "),
])
def test_an_unreachable_drone_is_an_error_after_the_connect_timeout(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], uri: str, message: str) -> None:
    config = tmp_path / "quick.toml"
    config.write_text("[runtime]\nconnect_timeout_s = 1.0\n")
    out = tmp_path / "nothing"
    began = time.monotonic()
    port = free_udp_port()  # nobody answers there
    link = uri.format(port=port, base=min(port, 65526) - 6)
    code = main(["fly", "--link", link, "--config", str(config), "--no-zenoh", "--out", str(out)])
    elapsed = time.monotonic() - began
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("groundstation fly: error: ") and message in err
    assert "Traceback" not in err and len(err.splitlines()) == 1
    assert 1.0 <= elapsed < 5.0
    assert not out.exists()  # no empty log left behind


@pytest.mark.parametrize(("argv", "message"), [
    (["--fast", "--link", "mavlink+udp://127.0.0.1:14550"], "--fast flies the in-process"),
    (["--link", "tcp://127.0.0.1:1"], "unknown link scheme 'tcp://'"),
    (["--link", "sim://far?x=1", "--no-zenoh"], "sim:// takes no host or options"),
    (["--scenario", "missing.toml"], "missing.toml: cannot read"),
    (["--zenoh-listen", "localhost"], "--zenoh-listen"),
])
def test_bad_arguments_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                           argv: list[str], message: str) -> None:
    assert main(["fly", "--out", str(tmp_path / "x"), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_replay_refuses_what_is_not_a_flight_log(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "other.jsonl"
    log.write_text('{"kind": "event", "t_s": 0}\n')
    assert main(["replay", str(log)]) == 2
    assert "not a flight log" in capsys.readouterr().err
    assert main(["replay", str(CONFIGS / "fig14_room.toml")]) == 2


@pytest.mark.parametrize(("tick", "message"), [
    ('{"kind":"tick","t_s":0.1,"timing":{"compute_ms":1,"latency_ms":null,"overrun":false}}',
     "a 'tick' record: no field 'phase'"),
    ('{"kind":"tick","t_s":"0.1","phase":"landed"}', "field 't_s' is missing or of the wrong"),
    ('{"kind":"tick","t_s":NaN,"phase":"landed"}', "log.jsonl:2: not a flight-log record"),
    ('{"kind":"path","t_s":0.1,"reason":"plan","waypoints":[["a",1]]}', "field 'waypoints'"),
])
def test_replay_of_a_log_with_bad_records_is_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], tick: str, message: str) -> None:
    """Each was a traceback (KeyError, TypeError) or a NaN accepted (issue 11, finding 10)."""
    log = tmp_path / "log.jsonl"
    log.write_text('{"kind":"header","t_s":0}\n' + tick + "\n")
    assert main(["replay", str(log)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
