"""The excitation log: written, read back, and every way it can be unreadable."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from groundstation.errors import InputError
from groundstation.identification.log import SCHEMA, ExcitationLogWriter, read_excitation_log


def test_round_trip_and_yaw_unwrapped(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    with ExcitationLogWriter(path, {"x": 0.1, "yaw": 0.005}) as log:
        for k in range(5):
            log.sample(k * 0.1, "x", 0.05 * k, 0.01 * k)
        for k in range(5):
            log.sample(1.0 + k * 0.005, "yaw", 0.2, math.remainder(3.0 + 0.1 * k, math.tau))
    records = read_excitation_log(path)
    assert list(records) == ["x", "yaw"]
    assert records["x"].sample_period_s == 0.1 and records["yaw"].sample_period_s == 0.005
    assert records["x"].input.tolist() == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2])
    assert records["x"].t_s.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4])
    # The heading crossed +-pi; the reader gives the continuous angle the model integrates.
    assert np.allclose(np.diff(records["yaw"].output), 0.1)


@pytest.mark.parametrize(("text", "says"), [
    ("", "empty"),
    ('{"axes": ["x"]}\n', "header"),
    (f'{{"schema": "{SCHEMA}", "axes": ["q"], "sample_period_s": {{"q": 0.1}}}}\n', "'q'"),
    (f'{{"schema": "{SCHEMA}", "axes": ["x"], "sample_period_s": {{"x": -1}}}}\n', "axis x"),
    (f'{{"schema": "{SCHEMA}", "axes": ["x"], "sample_period_s": {{"x": 0.1}}}}\nnot json\n',
     "line 2"),
    (f'{{"schema": "{SCHEMA}", "axes": ["x"], "sample_period_s": {{"x": 0.1}}}}\n'
     '{"t_s": 0, "axis": "y", "input": 0, "output": 0}\n', "line 2"),
    (f'{{"schema": "{SCHEMA}", "axes": ["x"], "sample_period_s": {{"x": 0.1}}}}\n'
     '{"t_s": 0, "axis": "x", "input": "0", "output": 0}\n', "line 2"),
])
def test_bad_logs_are_named(tmp_path: Path, text: str, says: str) -> None:
    path = tmp_path / "bad.jsonl"
    path.write_text(text)
    with pytest.raises(InputError, match=says) as caught:
        read_excitation_log(path)
    assert str(path) in str(caught.value)


def test_unreadable_files_are_input_errors(tmp_path: Path) -> None:
    for path in (tmp_path, tmp_path / "missing.jsonl", Path("/dev/full")):
        with pytest.raises(InputError, match="cannot read"):
            read_excitation_log(path)
