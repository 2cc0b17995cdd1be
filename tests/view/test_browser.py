"""The live map in a real browser: headless Chromium (Debian's `chromium` and
`chromium-driver`, installed by .ci/run) driven by Selenium, watching a real-time flight of
the default room (`groundstation fly --view`: the in-process emulator over real UDP, the bus
on a loopback port). The test reads the page's DOM as it flies, clicks the map, and checks
the screenshot it saves."""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from tests.support.ports import free_tcp_port
from tests.view.conftest import NEEDS_CHROMIUM

pytestmark = [pytest.mark.realtime, NEEDS_CHROMIUM]
pytest.importorskip("selenium.webdriver")
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

FLIGHT_TIMEOUT_S = 150.0
SAMPLE_PERIOD_S = 0.2
ON_PATH_M = 0.05  # a marker position is on the flown path within the rounding of the payload
GOAL = (3.0, 3.0)  # the default room's goal: clicked again mid-flight, the flight is unchanged
READ_PAGE = """
const drone = document.querySelector('#drones .drone'), map = document.getElementById('map');
const reply = document.getElementById('reply'), camera = document.getElementById('camera');
return {camera: {updates: Number(camera.dataset.updates), tiles: Number(camera.dataset.tiles),
                 src: document.getElementById('camera-image').src.slice(0, 23),
                 outlines: document.querySelectorAll('#camera-tiles polygon').length,
                 read: document.querySelectorAll('#camera-tiles polygon:not(.not-read)').length},
        phase: document.body.dataset.phase, connected: document.body.dataset.connected,
        x: drone ? Number(drone.dataset.x) : null, y: drone ? Number(drone.dataset.y) : null,
        sensed: Number(map.dataset.sensedCount), abandoned: Number(map.dataset.abandonedPaths),
        reasons: [...document.querySelectorAll('#paths .path, #abandoned .path')]
                   .map((p) => p.dataset.reason),
        accepted: reply.dataset.accepted, reply: reply.textContent};
"""
# The click's offset from the map's centre (Selenium's origin) that lands on room (x, y).
OFFSET_OF = """
const map = document.getElementById('map'), world = document.getElementById('world');
const p = map.createSVGPoint(); p.x = arguments[0]; p.y = arguments[1];
const at = p.matrixTransform(world.getScreenCTM()), box = map.getBoundingClientRect();
return [at.x - box.left - box.width / 2, at.y - box.top - box.height / 2];
"""


@pytest.fixture
def flight(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[bytes], Path, str]]:
    """`groundstation fly --view` in real time; its folder and the page's address."""
    out, stderr = tmp_path / "flight", tmp_path / "fly.stderr"
    with stderr.open("wb") as err:
        proc = subprocess.Popen(
            [sys.executable, "-m", "groundstation", "fly", "--view", "--view-port", "0",
             "--zenoh-listen", f"tcp/127.0.0.1:{free_tcp_port()}", "--out", str(out), "--json"],
            stdout=subprocess.PIPE, stderr=err, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 30.0
        while not (found := re.search(r"view: (http://\S+)", stderr.read_text())):
            assert proc.poll() is None and time.monotonic() < deadline, stderr.read_text()
            time.sleep(0.1)
        yield proc, out, found.group(1)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


def _distance_to_polyline_m(point: tuple[float, float], line: list[tuple[float, float]]) -> float:
    best = math.inf
    for (ax, ay), (bx, by) in itertools.pairwise(line):
        dx, dy = bx - ax, by - ay
        t = 0.0 if dx == dy == 0 else max(0.0, min(1.0, ((point[0] - ax) * dx + (point[1] - ay)
                                                         * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(point[0] - ax - t * dx, point[1] - ay - t * dy))
    return best


def _followed_the_log(samples: list[dict[str, Any]], log: Path) -> None:
    """The marker went along the flown path: every position it showed is on the logged
    estimate, and together they span the flight from start to goal."""
    flown = [(r["estimate"]["x_m"], r["estimate"]["y_m"])
             for r in map(json.loads, log.read_text().splitlines())
             if r["kind"] == "tick" and r["estimate"] is not None]
    shown = [(s["x"], s["y"]) for s in samples if s["x"] is not None]
    assert len(set(shown)) > 20
    assert max(_distance_to_polyline_m(p, flown) for p in shown) < ON_PATH_M
    assert math.dist(shown[0], (0.5, 0.5)) < 0.2 and math.dist(shown[-1], GOAL) < 0.2


def test_the_page_follows_a_real_time_flight_and_sends_a_goal(
        browser: Any, flight: tuple[subprocess.Popen[bytes], Path, str], tmp_path: Path) -> None:
    proc, out, url = flight
    browser.get(url)
    samples: list[dict[str, Any]] = []
    clicked = False
    deadline = time.monotonic() + FLIGHT_TIMEOUT_S
    while time.monotonic() < deadline:
        page = browser.execute_script(READ_PAGE)
        samples.append(page)
        if page["phase"] == "landed":
            break
        if not clicked and page["phase"] == "follow" and page["sensed"] > 0:
            dx, dy = browser.execute_script(OFFSET_OF, *GOAL)
            ActionChains(browser).move_to_element_with_offset(
                browser.find_element(By.ID, "map"), round(dx), round(dy)).click().perform()
            clicked = True
        time.sleep(SAMPLE_PERIOD_S)
    last = samples[-1]
    screenshot = tmp_path / "view.png"
    browser.save_screenshot(str(screenshot))
    summary = json.loads(proc.communicate(timeout=60)[0])

    assert last["phase"] == "landed", last
    assert clicked and last["accepted"] == "true", last["reply"]
    assert "goal" in last["reply"] and "accepted" in last["reply"]
    # The sensed obstacle is drawn, and the path it forced is there with the abandoned ones.
    assert last["sensed"] >= 1 and last["abandoned"] >= 1 and "replan" in last["reasons"]
    first_sensed = next(i for i, s in enumerate(samples) if s["sensed"] > 0)
    assert any(s["x"] is not None for s in samples[:first_sensed])
    _followed_the_log(samples, out / "flight.jsonl")
    assert summary["outcome"] == "reached", summary
    # The camera's frames (2 Hz) with the tiles in them: the image changed all the way.
    updates = [s["camera"]["updates"] for s in samples]
    assert updates == sorted(updates) and updates[-1] >= 20, updates[-1]
    assert last["camera"]["src"] == "data:image/jpeg;base64,"
    assert any(s["camera"]["tiles"] > 0 and s["camera"]["outlines"] == s["camera"]["tiles"]
               for s in samples)
    assert any(s["camera"]["read"] > 0 for s in samples)  # the tiles the fix read stand out
    # Not blank: the room's tiles, the drone's colour and the obstacles are all in the image.
    image = cv2.imread(str(screenshot))
    assert image is not None and image.shape[0] > 400
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50
    drone_bgr = np.array([0xc0, 0x65, 0x15])
    assert (np.abs(image.astype(int) - drone_bgr).sum(axis=2) < 30).sum() > 100


def test_the_page_plays_a_replayed_flight(browser: Any, tmp_path: Path) -> None:
    """`groundstation replay --view` of a lockstep flight's log, at 4x: the marker moves
    along the logged estimate from start to goal and the phase reaches `landed`."""
    out = tmp_path / "flight"
    subprocess.run([sys.executable, "-m", "groundstation", "fly", "--fast", "--no-zenoh",
                    "--out", str(out)], capture_output=True, timeout=180, check=True)
    with subprocess.Popen(
            [sys.executable, "-m", "groundstation", "replay", str(out / "flight.jsonl"),
             "--view", "--view-port", "0", "--speed", "4x", "--serve-after-s", "0"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) as proc:
        try:
            assert proc.stderr is not None
            found = re.search(r"view: (http://\S+)", proc.stderr.readline())
            assert found, proc.stderr.read()
            browser.get(found.group(1))
            samples: list[dict[str, Any]] = []
            deadline = time.monotonic() + FLIGHT_TIMEOUT_S
            while time.monotonic() < deadline:
                samples.append(page := browser.execute_script(READ_PAGE))
                if page["phase"] == "landed":
                    break
                time.sleep(SAMPLE_PERIOD_S / 2)
            assert proc.wait(timeout=60) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
    assert samples[-1]["phase"] == "landed" and samples[-1]["abandoned"] >= 1
    _followed_the_log(samples, out / "flight.jsonl")
