"""Whole missions in lockstep through the runtime, the loopback link and the emulator:
the paper's rooms reached without a collision (on the emulator's truth), and one seed
flying the same trajectory twice."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.runtime.summary import summarize
from tests.runtime.lockstep import DEFAULT_SCENARIO, fly_lockstep
from tests.support.paths import CONFIGS


@pytest.mark.realtime
async def test_the_default_room_is_flown_around_the_unknown_obstacle(tmp_path: Path) -> None:
    flown = await fly_lockstep(tmp_path)
    summary = summarize(flown.records, log="", plot=None)
    assert summary["outcome"] == "reached" and summary["reached"]
    assert summary["collisions"] == 0
    assert summary["replans"] >= 1
    # The re-plans were for the unknown obstacle: every sensed box lies on it (grown by
    # the obstacle map's cell), and the first path ran through its safety region.
    unknown = flown.setup.scenario.unknown_obstacles[0]
    for box in flown.mission.navigator.sensed:
        assert unknown.x_m - 0.1 - 1e-9 <= box.x_m <= unknown.x_m + unknown.width_m
        assert unknown.y_m - 0.1 - 1e-9 <= box.y_m <= unknown.y_m + unknown.depth_m
    assert flown.mission.navigator.sensed_unknown() == flown.setup.scenario.unknown_indices
    assert summary["true_path_error_rms_m"] < 0.05
    assert summary["true_path_error_max_m"] < 0.15
    sim = flown.emulator.sim
    goal = flown.setup.scenario.mission.goal
    assert sim.phase.value == "landed" and not sim.armed
    assert abs(sim.pose.x_m - goal[0]) < 0.05 and abs(sim.pose.y_m - goal[1]) < 0.05
    phases = [e["details"]["phase"] for e in flown.events("phase")]
    assert phases[:3] == ["takeoff", "altitude", "follow"]
    assert phases[-3:] == ["hover", "landing", "landed"]


@pytest.mark.realtime
@pytest.mark.parametrize("name", ["fig6_goal_near_obstacles", "fig7_collinear", "u_trap"])
async def test_the_paper_rooms_are_reached_with_the_global_layer(tmp_path: Path,
                                                                 name: str) -> None:
    flown = await fly_lockstep(tmp_path, CONFIGS / f"{name}.toml")
    assert flown.setup.planner.method == "mpfm+global"
    summary = summarize(flown.records, log="", plot=None)
    assert (summary["outcome"], summary["collisions"]) == ("reached", 0)
    assert summary["true_path_error_max_m"] < 0.15
    score = flown.emulator.sim.score()
    assert score["reached_goal"] and score["min_clearance_m"] > 0


def _noisy(tmp_path: Path) -> Path:
    """The default room with light gusts and sensor noise, so that the seed matters. (The
    default gusts, 8 cm/s, can push the drone out of the geofence while the autopilot takes
    off, before the ground station may steer: that lands it, as the rules say.)"""
    path = tmp_path / "noisy.toml"
    path.write_text(DEFAULT_SCENARIO.read_text() + "\n[sim.gusts]\nenabled = true\n"
                    "std_mps = 0.03\n[sim.velocity_noise]\nenabled = true\n"
                    "[sim.camera.noise]\nenabled = true\n")
    return path


@pytest.mark.realtime
async def test_one_seed_flies_one_trajectory(tmp_path: Path) -> None:
    scenario = _noisy(tmp_path)
    first = await fly_lockstep(tmp_path, scenario, seed=5)
    second = await fly_lockstep(tmp_path, scenario, seed=5)
    other = await fly_lockstep(tmp_path, scenario, seed=6)
    trajectory = first.emulator.sim.trajectory()
    assert len(trajectory) > 500
    assert trajectory == second.emulator.sim.trajectory()
    assert [t["estimate"] for t in first.ticks()] == [t["estimate"] for t in second.ticks()]
    assert [t["command"] for t in first.ticks()] == [t["command"] for t in second.ticks()]
    assert trajectory != other.emulator.sim.trajectory()
    assert first.mission.outcome == other.mission.outcome == "reached"
