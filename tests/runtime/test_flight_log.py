"""The flight log parses record by record, survives NaN and a torn last line."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from groundstation.errors import InputError
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log


def test_records_round_trip_with_nan_as_null(tmp_path: Path) -> None:
    path = tmp_path / "flight.jsonl"
    with FlightLogWriter(path) as log:
        log.append({"kind": "header", "t_s": 0.0}, now_s=0.0)
        log.append({"kind": "event", "t_s": 0.1, "x_m": math.nan, "cmd": (0.1, math.inf)},
                   now_s=0.1)
    records = list(read_flight_log(path))
    assert records == [{"kind": "header", "t_s": 0.0},
                       {"kind": "event", "t_s": 0.1, "x_m": None, "cmd": [0.1, None]}]


def test_flushes_at_least_every_100_ms(tmp_path: Path) -> None:
    path = tmp_path / "flight.jsonl"
    log = FlightLogWriter(path)
    log.append({"kind": "event", "t_s": 0.0}, now_s=0.0)  # first record flushes
    log.append({"kind": "event", "t_s": 0.05}, now_s=0.05)  # buffered
    assert len(list(read_flight_log(path))) == 1
    log.append({"kind": "event", "t_s": 0.1}, now_s=0.1)
    assert len(list(read_flight_log(path))) == 3
    log.close()


def test_a_torn_last_line_is_ignored_but_a_bad_middle_line_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "flight.jsonl"
    path.write_text('{"kind":"event","t_s":0}\n{"kind":"event","t_s":0.0')
    assert len(list(read_flight_log(path))) == 1
    path.write_text('{"kind":"event","t_s":0}\ngarbage\n{"kind":"event","t_s":1}\n')
    with pytest.raises(InputError, match=r"flight\.jsonl:2: not a flight-log record"):
        list(read_flight_log(path))
    with pytest.raises(InputError, match="cannot read flight log"):
        list(read_flight_log(tmp_path / "missing.jsonl"))
