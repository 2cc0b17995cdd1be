"""Bad input on every command line is one line naming what was wrong, exit status 2, never a
traceback (issue 11, finding 10).

The cases are generated from the parsers themselves (`groundstation.cli.COMMANDS` and
`sim_bridge`'s), so an option added later is covered: every option that takes a path gets a
directory, a file under a missing folder and /dev/full; every numeric one NaN, -1 and 1e9
(unless `LEGAL` says that value is a real one for it); every `--config` and `--scenario` a
file with each of the bad keys of `BAD_CONFIGS` / `BAD_SCENARIOS`. Each runs in-process
through `main`; a few run as real subprocesses to see the whole stderr of the programs.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import pytest

from groundstation import cli, cli_args
from groundstation.localization.render import render_camera_view
from groundstation.runtime.flight_log import FlightLogWriter
from groundstation.runtime.records import scenario_snapshot
from groundstation.scenario import load_scenario
from groundstation.types import Pose
from sim_bridge import __main__ as sim_bridge_main
from tests.localization.frames import CAMERA, FLOOR
from tests.support.paths import CONFIGS, REPO_ROOT
from tests.support.ports import free_tcp_port

SCENARIO = CONFIGS / "fig14_room.toml"
NUMBERS = ("nan", "-1", "1e9")
NUMBER_TYPES: tuple[Callable[[str], object], ...] = (
    int, float, cli_args.port_number, cli_args.positive_float)
# Values a numeric option really takes: -1 rad of roll is a pose, a goal may be at 1e9 m for
# the command tool (the ground station refuses it against its room), 1e9 s is a long watch.
LEGAL: dict[tuple[str, str], set[str]] = {
    ("localize", "--roll-rad"): {"-1"},
    ("localize", "--pitch-rad"): {"-1"},
    ("cmd", "coordinates"): {"-1", "1e9"},
    ("watch", "--duration-s"): {"1e9"},
    ("view", "--duration-s"): {"1e9"},
    ("sim_bridge", "--duration-s"): {"1e9"},
}
# What each command needs besides the option under test, so that only that option is bad.
# `{frame}` is a camera frame, `{tmp}` the test's folder, `{port}` a port nobody serves.
BASELINES: dict[str, tuple[dict[str, list[str]], list[str]]] = {
    "plan": ({"scenario": [str(SCENARIO)]}, []),
    "localize": ({"image": ["{frame}"]}, []),
    "patterns": ({}, ["--out", "{tmp}/tiles.png"]),
    "tune": ({}, []),
    "fly": ({}, ["--fast", "--no-zenoh", "--out", "{tmp}/flight"]),
    "experiment": ({}, ["--fast", "--axes", "x", "--duration-s", "9", "--out",
                        "{tmp}/experiment"]),
    "watch": ({}, ["--connect", "tcp/127.0.0.1:{port}", "--count", "1", "--duration-s", "1"]),
    "cmd": ({"kind": ["goal"], "coordinates": ["1", "1"]},
            ["--connect", "tcp/127.0.0.1:{port}"]),
    "view": ({}, ["--connect", "tcp/127.0.0.1:{port}", "--port", "0", "--duration-s", "1"]),
    "replay": ({"log": ["{log}"]}, []),
    "identify": ({"log": [str(REPO_ROOT / "tests/identification/data/x_axis.jsonl")]}, []),
    "paper": ({}, ["--quick", "--out", "{tmp}/paper"]),
    "sim_bridge": ({}, ["--scenario", str(SCENARIO), "--lockstep", "--duration-s", "0.1",
                        "--no-camera", "--mavlink-port", "0"]),
}
# Paths whose folder is made when missing (a missing folder is no mistake there).
MADE_WHEN_MISSING = {("fly", "--out"), ("experiment", "--out"), ("cmd", "--key"), ("view", "--key"),
                     ("paper", "--out")}
BAD_CONFIGS = {  # a --config file: its text, and the key the error must name
    "unknown table": ("[bogus]\nx = 1\n", "[bogus]"),
    "loop rate": ("[control]\nloop_rate_hz = 1e9\n", "loop_rate_hz"),
    "distortion": ("[localization.camera]\ndistortion = [1e9, 0.0, 0.0, 0.0, 0.0]\n",
                   "distortion"),
}
# The tables of a config each command reads (a table it does not read is not its business).
READS = {"plan": {"planner"}, "localize": {"localization"}, "patterns": {"localization"},
         "tune": {"control", "plant"}, "replay": {"localization"}}
TABLE_OF = {"loop rate": "control", "distortion": "localization"}
BAD_SCENARIOS = {  # a scenario file: how it differs from fig14_room.toml, the key named
    "1e9 m room": (("x_max_m = 3.5", "x_max_m = 1e9"), "x_max_m"),
    "1e26 m edge": (("width_m = 0.6", "width_m = 1e26"), "width_m"),
    "altitude": (("altitude_m = 1.2", "altitude_m = 1e9"), "altitude_m"),
}


@dataclass(frozen=True)
class Case:
    program: str  # a groundstation command, or "sim_bridge"
    option: str  # the option (or positional's dest) under test
    value: str

    @property
    def id(self) -> str:
        return f"{self.program} {self.option} {self.value}"


def _parsers() -> Iterator[tuple[str, argparse.ArgumentParser]]:
    parser, _ = cli.build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(commands.choices) == set(cli.COMMANDS)
    yield from commands.choices.items()
    yield "sim_bridge", sim_bridge_main.build_parser()


def _name(action: argparse.Action) -> str:
    return action.option_strings[-1] if action.option_strings else action.dest


def _cases() -> Iterator[Case]:
    for program, parser in _parsers():
        for action in parser._actions:
            name = _name(action)
            if action.type is Path or (program, name) == ("sim_bridge", "--scenario"):
                # A folder to write into (DIR) may exist: there, an existing file is wrong.
                where = "{file}" if action.metavar == "DIR" else "{dir}"
                for value in (where, "{tmp}/missing/x.toml", "/dev/full"):
                    if value == "{tmp}/missing/x.toml" and (program, name) in MADE_WHEN_MISSING:
                        value = "/proc/groundstation-test/x"
                    yield Case(program, name, value)
            elif action.type in NUMBER_TYPES:
                for value in sorted(set(NUMBERS) - LEGAL.get((program, name), set())):
                    yield Case(program, name, value)
            if name in ("--config", "--scenario"):
                table = BAD_CONFIGS if name == "--config" else BAD_SCENARIOS
                for what in table:
                    if TABLE_OF.get(what, "") in READS.get(program, {TABLE_OF.get(what, "")}):
                        yield Case(program, name, f"{{{name[2:]}:{what}}}")
            if name in ("--zenoh-listen", "--zenoh-connect", "--connect"):
                for value in ("foo", "tcp/127.0.0.1:99999"):
                    yield Case(program, name, value)
            if name.endswith("-bind"):
                yield Case(program, name, "999.1.1.1")
            if name == "--mavlink-gcs":
                yield from (Case(program, name, v) for v in ("127.0.0.1:0", "999.1.1.1:14550"))
            if name == "--link":
                yield Case(program, name, "")
            if (program, name) == ("fly", "--vehicle"):  # not among the [[vehicles]]
                yield Case(program, name, "zulu")
            if name == "--foxglove":
                yield from (Case(program, name, v)
                            for v in ("foo", "127.0.0.1:99999", "999.1.1.1:8766",
                                      "0.0.0.0:8766"))


CASES = list(_cases())


def _value(text: str, tmp_path: Path) -> str:
    """The case's value with its placeholders made real files."""
    if text.startswith("{config:"):
        body, _ = BAD_CONFIGS[text[len("{config:"):-1]]
        path = tmp_path / "bad-config.toml"
        path.write_text(body)
        return str(path)
    if text.startswith("{scenario:"):
        (old, new), _ = BAD_SCENARIOS[text[len("{scenario:"):-1]]
        source = SCENARIO.read_text()
        assert old in source
        path = tmp_path / "bad-scenario.toml"
        path.write_text(source.replace(old, new, 1))
        return str(path)
    (tmp_path / "a-folder").mkdir(exist_ok=True)
    (tmp_path / "a-file").write_text("")
    return (text.replace("{dir}", str(tmp_path / "a-folder"))
            .replace("{file}", str(tmp_path / "a-file")).replace("{tmp}", str(tmp_path)))


def _argv(case: Case, tmp_path: Path, frame: Path, log: Path) -> tuple[list[str], str]:
    """The command line of `case`, and the bad value as given on it."""
    positionals, options = BASELINES[case.program]
    parser = dict(_parsers())[case.program]
    value = _value(case.value, tmp_path)
    argv = [] if case.program == "sim_bridge" else [case.program]
    port = str(free_tcp_port())
    for action in parser._actions:
        if not action.option_strings and action.dest in positionals:
            argv += [value] if action.dest == case.option else positionals[action.dest]
    argv += options
    if case.option.startswith("-"):
        argv += [f"{case.option}={value}"]  # `=`: a value such as -1 is not an option
    return [a.replace("{frame}", str(frame)).replace("{log}", str(log))
            .replace("{tmp}", str(tmp_path))
            .replace("{port}", port) for a in argv], value


def _expected_name(case: Case, value: str) -> list[str]:
    """What the one error line must name: the option (or its metavar), the key, or the
    value given."""
    if case.value.startswith("{config:"):
        return [BAD_CONFIGS[case.value[8:-1]][1]]
    if case.value.startswith("{scenario:"):
        return [BAD_SCENARIOS[case.value[10:-1]][1]]
    action = next(a for a in dict(_parsers())[case.program]._actions
                  if _name(a) == case.option)
    metavar = action.metavar if isinstance(action.metavar, tuple) else (action.metavar or "",)
    return [n for n in (case.option, value, *metavar) if n]


@pytest.fixture(scope="module")
def frame(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("frame") / "frame.png"
    pose = Pose(1.3, 2.2, 1.1, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.5)
    assert cv2.imwrite(str(path), render_camera_view(pose, CAMERA, FLOOR))
    return path


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short flight log that `replay` reads."""
    path = tmp_path_factory.mktemp("log") / "flight.jsonl"
    timing = {"compute_ms": 1.0, "latency_ms": None, "overrun": False}
    with FlightLogWriter(path) as writer:
        for record in (
            {"kind": "header", "t_s": 0.0, "scenario": scenario_snapshot(
                load_scenario(SCENARIO))},
            {"kind": "tick", "t_s": 0.1, "phase": "landed", "timing": timing},
            {"kind": "end", "t_s": 0.2, "outcome": "checks_failed", "reached": False,
             "replans": 0, "takeoff_t_s": None, "landed_t_s": None},
        ):
            writer.append(record, now_s=record["t_s"])  # type: ignore[arg-type]
    return path


def _run(program: str, argv: list[str]) -> int:
    try:
        if program == "sim_bridge":
            return sim_bridge_main.main(argv)
        return cli.main(argv)
    except SystemExit as exc:  # argparse's own errors
        return int(exc.code or 0)


def test_every_command_and_option_has_cases() -> None:
    programs = {case.program for case in CASES}
    assert programs == {*cli.COMMANDS, "sim_bridge"}
    assert set(BASELINES) == programs, "give a new command a baseline in BASELINES"


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_bad_input_is_one_line_and_exit_2(case: Case, tmp_path: Path, frame: Path, log: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    argv, value = _argv(case, tmp_path, frame, log)
    code = _run(case.program, argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, (argv, captured.out[-300:], captured.err[-600:])
    assert "Traceback" not in captured.err
    assert len(lines) == 1, captured.err
    assert any(name in lines[0] for name in _expected_name(case, value)), (lines[0], argv)


@pytest.mark.realtime  # three interpreters that import the project: about 10 s
@pytest.mark.parametrize("argv", [
    [sys.executable, "-m", "sim_bridge", "--scenario", str(SCENARIO), "--mavlink-port",
     "99999"],
    [sys.executable, "-m", "groundstation.cli", "fly", "--link", "", "--no-zenoh"],
    [sys.executable, "-m", "groundstation.cli", "replay", "/dev/full"],
], ids=["sim_bridge port", "fly empty link", "replay dev-full"])
def test_the_programs_say_it_in_one_line(argv: list[str], tmp_path: Path) -> None:
    done = subprocess.run(argv, cwd=REPO_ROOT, capture_output=True, text=True, timeout=60,
                          env={**os.environ, "PYTHONPATH": str(REPO_ROOT)}, check=False)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
