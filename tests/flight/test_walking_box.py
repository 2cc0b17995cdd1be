"""A box walking across the planned path (configs/walking_box.toml), flown in lockstep through
the real runtime and the in-process emulator: the range sensor's hits become a moving track,
the drone goes round it or lets it pass, reaches the goal without a collision on the
emulator's truth, and the static map keeps no trail of boxes behind it. The flight figure
draws the box's true walk and the track."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from groundstation.plots.flight import moving_layers, save_flight_png
from groundstation.runtime.summary import summarize
from tests.runtime.lockstep import fly_lockstep
from tests.support.paths import CONFIGS

SCENARIO = CONFIGS / "walking_box.toml"
# start_s for each speed: the box crosses the straight path (y = 1.75 m, 1.4 m from its first
# point) about 7.7 s into the emulator's time, as the drone comes up to it.
START_S = {0.3: 3.0, 0.6: 5.33}


def _at_speed(tmp_path: Path, speed_mps: float) -> Path:
    text = SCENARIO.read_text()
    assert "speed_mps = 0.3\nstart_s = 3.0\n" in text
    path = tmp_path / "walking_box.toml"
    path.write_text(text.replace("speed_mps = 0.3\nstart_s = 3.0\n",
                                 f"speed_mps = {speed_mps}\nstart_s = {START_S[speed_mps]}\n"))
    return path


@pytest.mark.parametrize("speed_mps", [0.3, 0.6])
async def test_a_box_walking_across_the_path_is_avoided(tmp_path: Path,
                                                        speed_mps: float) -> None:
    flown = await fly_lockstep(tmp_path, _at_speed(tmp_path, speed_mps))
    summary = summarize(flown.records, log="", plot=None)
    assert (summary["outcome"], summary["collisions"]) == ("reached", 0)
    score = flown.emulator.sim.score()
    assert score["reached_goal"] and score["collisions"] == 0
    # The box was tracked as moving, with about its speed, and the planner avoided it.
    tracked = [m for t in flown.ticks() for m in t["moving"] if m["key"].startswith("track:")]
    assert tracked, "the walking box was never a moving obstacle"
    # Each estimate once (the ticks repeat one until the next sweep updates it). Fully in
    # view the track has the box's speed; while part of the box is out of range the hits'
    # centroid moves slower (down to half the speed at the range's end).
    estimates = {m["seen_t_s"]: math.hypot(m["vx_mps"], m["vy_mps"]) for m in tracked}
    assert abs(max(estimates.values()) - speed_mps) < 0.06
    assert all(0.5 * speed_mps < v < 1.3 * speed_mps for v in estimates.values())
    # No trail: the static map holds nothing (the room has no other obstacle).
    assert flown.mission.navigator.sensed == ()
    # The figure draws the true walk and the track.
    layers = moving_layers(flown.records[0], flown.records)
    (walk,) = layers.walks
    assert len(walk[1]) > 100 and any(k.startswith("track:") for k in layers.tracks)
    png = tmp_path / "walking_box.png"
    save_flight_png(png, flown.records)
    assert png.stat().st_size > 10_000


@pytest.mark.realtime
async def test_a_drone_hovering_on_its_goal_steps_aside_from_a_box_walking_at_it(
        tmp_path: Path) -> None:
    """The drone hovers 10 s on its goal, and a box walks along its line straight at it:
    nobody else moves for it, so it steps out of the box's way (flight/traffic.py) instead
    of being hit, as it was before it could."""
    text = SCENARIO.read_text()
    for old, new in (("goal = [3.0, 1.75]", "goal = [1.9, 1.75]"),
                     ("path = [[1.9, 0.35], [1.9, 3.15]]", "path = [[3.3, 1.75], [0.2, 1.75]]"),
                     ("start_s = 3.0\n", "start_s = 9.5\n")):  # the drone hovers from 9.1 s
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "box_at_the_goal.toml"
    path.write_text(text + "\n[runtime.mission]\narrival_hover_s = 10.0\n")
    flown = await fly_lockstep(tmp_path, path)
    score = flown.emulator.sim.score()
    assert score["reached_goal"] and score["collisions"] == 0, score
    stepped = [r for r in flown.records if r["kind"] == "event"
               and r["message"].startswith("stepping aside")]
    assert stepped, "the drone never stepped aside"
    # Out of the box's line: where it went is off y = 1.75 m by more than both half-widths.
    last = stepped[-1]["details"]
    assert abs(last["y_m"] - 1.75) > 0.2 + 0.2


async def test_a_box_standing_on_the_goal_then_leaving_lets_the_drone_on(tmp_path: Path) -> None:
    """A cart stands on the goal: the drone senses it, finds no path (NO_PATH) and holds.
    The cart is pushed off at 0.8 m/s, too briefly in view to be tracked as moving; the
    sweeps see through where it stood, the map frees those cells, and the drone plans
    again and lands on the goal instead of giving up."""
    text = SCENARIO.read_text()
    for old, new in (("path = [[1.9, 0.35], [1.9, 3.15]]", "path = [[3.0, 1.75], [3.0, 3.1]]"),
                     ("speed_mps = 0.3\nstart_s = 3.0\n", "speed_mps = 0.8\nstart_s = 13.0\n")):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "cart_on_the_goal.toml"
    path.write_text(text)
    flown = await fly_lockstep(tmp_path, path)
    score = flown.emulator.sim.score()
    assert score["reached_goal"] and score["collisions"] == 0, score
    phases = [r["message"] for r in flown.records if r["kind"] == "event"
              and r["message"].startswith(("no_path:", "follow:"))]
    assert phases[0].startswith("follow: path 1") and phases[1].startswith("no_path:")
    assert phases[2].startswith("follow: path 2 (replan)")
    assert flown.mission.navigator.obstacle_map.freed > 0
    assert flown.mission.navigator.sensed == ()
