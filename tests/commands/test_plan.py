"""`groundstation plan`: JSON and PNG output, exit codes, errors without tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundstation.cli import main
from groundstation.plots.room import KNOWN_RGB, SAFETY_RGB, SENSED_RGB
from tests.support.paths import CONFIGS

KEYS = {"outcome", "reached", "path_length_m", "replans", "min_clearance_m", "compute_ms",
        "steps", "path"}


def _plan_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, object]:
    assert main(["plan", *args, "--json"]) == 0
    out = capsys.readouterr().out
    report: dict[str, object] = json.loads(out)
    return report


def test_json_report_of_the_default_flight(capsys: pytest.CaptureFixture[str]) -> None:
    report = _plan_json(capsys, str(CONFIGS / "fig14_room.toml"))
    assert set(report) == KEYS
    assert report["outcome"] == "reached" and report["reached"] is True
    assert isinstance(report["replans"], int) and report["replans"] >= 1
    path = np.array(report["path"])
    assert path.shape == (report["steps"] + 1, 2)  # type: ignore[operator]
    np.testing.assert_allclose(path[0], [0.5, 0.5])
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    assert abs(length - report["path_length_m"]) < 1e-3  # type: ignore[operator]
    assert report["min_clearance_m"] >= 0.25  # type: ignore[operator]
    assert report["compute_ms"] > 0  # type: ignore[operator]


def test_not_reaching_the_goal_is_data_and_exit_0(capsys: pytest.CaptureFixture[str]) -> None:
    report = _plan_json(capsys, str(CONFIGS / "fig6_goal_near_obstacles.toml"),
                        "--method", "pfm")
    assert report["outcome"] == "stall" and report["reached"] is False
    unsolvable = _plan_json(capsys, str(CONFIGS / "unsolvable.toml"))
    assert unsolvable["outcome"] == "no_path" and unsolvable["steps"] == 0


def test_config_file_replaces_the_defaults(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    config = tmp_path / "lab.toml"
    config.write_text('[planner]\nmethod = "pfm"\n')
    report = _plan_json(capsys, str(CONFIGS / "fig7_collinear.toml"), "--config", str(config))
    assert report["outcome"] == "stall"  # PFM, as the config says
    report = _plan_json(capsys, str(CONFIGS / "fig7_collinear.toml"), "--config", str(config),
                        "--method", "mpfm+global")
    assert report["outcome"] == "reached"  # the command line wins


def test_text_report(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(CONFIGS / "doorway.toml")]) == 0
    out = capsys.readouterr().out
    assert "doorway" in out and "mpfm+global: reached" in out and "re-plan" in out


def _has_colour(image: np.ndarray, hex_rgb: str, least: int) -> bool:
    rgb = [int(hex_rgb[i:i + 2], 16) for i in (1, 3, 5)]
    bgr = np.array(rgb[::-1])
    return int(np.all(np.abs(image.astype(int) - bgr) <= 8, axis=2).sum()) >= least


def test_png_is_drawn_with_the_papers_colours(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "plan.png"
    _plan_json(capsys, str(CONFIGS / "fig10_partly_unknown.toml"), "--png", str(png))
    image = cv2.imread(str(png))
    assert image is not None and image.shape == (800, 800, 3)
    assert _has_colour(image, KNOWN_RGB, 500)  # known obstacles, red
    assert _has_colour(image, SENSED_RGB, 500)  # unknown ones, sensed: orange
    assert _has_colour(image, SAFETY_RGB, 5000)  # inflation, yellow
    assert _has_colour(image, "#000000", 300)  # the path, black


def test_unsensed_unknown_obstacles_stay_black(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "plan.png"
    # No route at all: nothing is flown, nothing sensed.
    scenario = tmp_path / "blocked.toml"
    text = (CONFIGS / "unsolvable.toml").read_text() + (
        "\n[[obstacles]]\nx_m = 2.5\ny_m = 1.0\nwidth_m = 0.5\ndepth_m = 0.5\nknown = false\n")
    scenario.write_text(text)
    _plan_json(capsys, str(scenario), "--png", str(png))
    image = cv2.imread(str(png))
    assert image is not None
    assert not _has_colour(image, SENSED_RGB, 50)
    # 0.5 m x 0.5 m black box: about 90 x 90 pixels at this scale.
    assert _has_colour(image, "#000000", 5000)


@pytest.mark.realtime
@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["plan", "missing.toml"], "missing.toml: cannot read"),
        (["plan", str(CONFIGS / "doorway.toml"), "--config", "missing-lab.toml"],
         "missing-lab.toml: cannot read"),
        (["plan", str(CONFIGS / "doorway.toml"), "--png", "/nonexistent/dir/x.png"],
         "/nonexistent/dir/x.png: cannot write the figure"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_traceback(args: list[str], expected: str) -> None:
    done = subprocess.run([sys.executable, "-m", "groundstation.cli", *args],
                          capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 2
    assert expected in done.stderr
    assert "Traceback" not in done.stderr
    assert done.stderr.count("\n") == 1


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("width_m = 0.3", "width_m = -1", "[obstacles[0]] width_m: must be positive"),
        ('name = "doorway"', "", "missing required key 'name'"),
        ("goal = [3.0, 2.9]", "goal = [1.7, 0.5]",
         "[mission] goal: (1.7, 0.5) is inside the safety region"),
    ],
)
def test_bad_scenario_through_main(tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str,
                                   new: str, expected: str) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text((CONFIGS / "doorway.toml").read_text().replace(old, new, 1))
    assert main(["plan", str(bad), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith(f"groundstation plan: error: {bad}: {expected}")
    assert captured.err.count("\n") == 1
