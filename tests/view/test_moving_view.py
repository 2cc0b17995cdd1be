"""Several vehicles and what moves on the live page, in headless Chromium: two ground
stations' payloads (built by the bus schema's own functions: their states, paths and
`moving` messages) played into the real view server, as `replay --view` plays a log."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from groundstation.bus import schema
from groundstation.flight.moving import MovingObstacle
from groundstation.runtime.setup import load_setup
from groundstation.view import SPEEDS
from groundstation.view.playback import Playback, Timed
from groundstation.view.server import ViewServer, room_payload
from tests.bus.test_schema import report
from tests.support.paths import CONFIGS
from tests.view.conftest import NEEDS_CHROMIUM

pytestmark = [pytest.mark.realtime, NEEDS_CHROMIUM]

STARTS = {"a": (0.5, 1.75), "b": (3.0, 1.75)}  # a head-on swap across the 3.5 m room
HORIZON_S = 3.0
READ_PAGE = """
const drones = [...document.querySelectorAll('#drones .drone')];
return {
  drones: drones.map((d) => ({name: d.dataset.vehicle, x: Number(d.dataset.x),
                              colour: d.firstChild.getAttribute('fill'),
                              r: Number(d.firstChild.getAttribute('r'))})),
  moving: [...document.querySelectorAll('#moving .moving')].map((g) => ({
    by: g.dataset.by, key: g.dataset.key, x: Number(g.dataset.x),
    colour: g.querySelector('.moving-now').getAttribute('fill'),
    points: Number((g.querySelector('.prediction') || {dataset: {}}).dataset.points || 0),
    end: (g.querySelector('.prediction-end') || {dataset: {}}).dataset.ahead})),
  count: Number(document.getElementById('map').dataset.movingCount),
  card: document.getElementById('vehicle-a').textContent};
"""


def _prediction(o: MovingObstacle) -> list[schema.Predicted]:
    return [(t, o.x_m + o.vx_mps * t, o.y_m + o.vy_mps * t, o.radius_m + 0.05 * t)
            for t in (0.0, 1.0, 2.0, HORIZON_S)]


def _flight() -> list[Timed]:
    """Two seconds of a and b flying towards each other, each tracking the other (and a
    tracking a box walking across), published as the ground stations do."""
    items: list[Timed] = []
    for name, (x, y) in STARTS.items():
        goal = STARTS["b" if name == "a" else "a"]
        items.append(Timed(0.0, schema.topic_key(name, "path"), schema.path_payload(
            vehicle=name, time_s=0.0, revision=1, reason="plan", waypoints=[(x, y), goal],
            goal=goal)))
    for k in range(11):
        t = 0.2 * k
        at = {name: (x + (0.3 if name == "a" else -0.3) * t, y)
              for name, (x, y) in STARTS.items()}
        for name, (x, y) in at.items():
            items.append(Timed(t, schema.topic_key(name, "state"), schema.state_payload(report(
                vehicle=name, time_s=t, x_m=x, y_m=y, vx_mps=0.3 if name == "a" else -0.3,
                vy_mps=0.0, body_radius_m=0.2, goal=STARTS["b" if name == "a" else "a"]))))
        for name, other in (("a", "b"), ("b", "a")):
            peer = MovingObstacle(key=f"peer:{other}", x_m=at[other][0], y_m=at[other][1],
                                  vx_mps=0.3 if other == "a" else -0.3, vy_mps=0.0,
                                  radius_m=0.2, sigma_m=0.02, seen_s=t)
            tracked = [peer] + ([MovingObstacle(key="track:1", x_m=1.75, y_m=0.4 + 0.3 * t,
                                                vx_mps=0.0, vy_mps=0.3, radius_m=0.25,
                                                sigma_m=0.05, seen_s=t)] if name == "a" else [])
            items.append(Timed(t, schema.topic_key(name, "moving"), schema.moving_payload(
                vehicle=name, time_s=t, now_s=t, tracked=[(o, _prediction(o)) for o in tracked])))
    return items


async def test_the_page_shows_every_vehicle_and_every_moving_obstacle_with_its_prediction(
        browser: Any, tmp_path: Path) -> None:
    setup = load_setup(CONFIGS / "fig14_room.toml")
    playback = Playback(_flight(), SPEEDS["max"])
    async with ViewServer(room_payload(setup.scenario, setup.localization.pattern), playback,
                          port=0) as server:
        await asyncio.to_thread(browser.get, server.url)
        await asyncio.wait_for(playback.finished.wait(), 30.0)
        page: dict[str, Any] = {}
        async with asyncio.timeout(10.0):  # the page draws what arrived
            while page.get("count") != 3 or min(d["x"] for d in page["drones"]) < 1.1:
                page = await asyncio.to_thread(browser.execute_script, READ_PAGE)
                await asyncio.sleep(0.1)
        screenshot = tmp_path / "moving.png"
        await asyncio.to_thread(browser.save_screenshot, str(screenshot))

    drones = {d["name"]: d for d in page["drones"]}
    assert set(drones) == {"a", "b"} and drones["a"]["colour"] != drones["b"]["colour"]
    assert drones["a"]["r"] == 0.2  # the state's body_radius_m
    assert drones["a"]["x"] == pytest.approx(1.1) and drones["b"]["x"] == pytest.approx(2.4)
    moving = {(m["by"], m["key"]): m for m in page["moving"]}
    assert set(moving) == {("a", "peer:b"), ("a", "track:1"), ("b", "peer:a")}
    # A peer is drawn in that vehicle's own colour, where the newest message put it, with its
    # predicted track to the end of the horizon; a range track in the track colour.
    assert moving[("a", "peer:b")]["colour"] == drones["b"]["colour"]
    assert moving[("b", "peer:a")]["colour"] == drones["a"]["colour"]
    assert moving[("a", "peer:b")]["x"] == pytest.approx(2.4)
    assert moving[("a", "track:1")]["colour"] == "#c62828"
    assert all(m["points"] == 4 and float(m["end"]) == HORIZON_S for m in moving.values())
    assert "tracks" in page["card"] and "peer:b, track:1" in page["card"]
    # In the picture: both vehicles' colours and the track's red.
    image = cv2.imread(str(screenshot))
    assert image is not None
    for colour in (drones["a"]["colour"], drones["b"]["colour"], "#c62828"):
        bgr = np.array([int(colour[i:i + 2], 16) for i in (5, 3, 1)])
        assert (np.abs(image.astype(int) - bgr).sum(axis=2) < 30).sum() > 20, colour
