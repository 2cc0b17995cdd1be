"""Finding 7 of issue 11 in flight: at every moment of the path following, the distance the
drone would coast if the ground station died (its speed times the link timeout plus eq. (1)'s
dead time and time constant) fits inside its true clearance to the known obstacles and walls
(grown by the emulator's collision disc)."""

from __future__ import annotations

import math
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

from groundstation.control.speed_profile import stopping_time_s
from groundstation.planning.obstacle_model import Workspace
from sim_bridge.config import sim_config_from_scenario
from tests.runtime.lockstep import fly_lockstep

JOIN_S = 1.0  # the first second of `follow` joins the path from the take-off's drift
TRACKING_M = 0.06  # the true speed runs up to ~10 % above the reference speed


@pytest.mark.realtime
async def test_the_drone_always_has_room_to_stop_by_itself(tmp_path: Path) -> None:
    flown = await fly_lockstep(tmp_path)
    scenario, control = flown.setup.scenario, flown.setup.control
    body_m = sim_config_from_scenario(scenario).disc_radius_m
    room = Workspace.build(scenario.room, list(scenario.known_obstacles), body_m, 0.05)
    stop_s = stopping_time_s(control.follower.link_timeout_s, flown.setup.plant.x)
    follow = flown.first_event("phase", "follow:")
    arrived = flown.first_event("phase", "hover: arrived")
    truth = [r for r in flown.records if r["kind"] == "truth"]
    margins = []
    for a, b in pairwise(truth):
        if follow + JOIN_S <= a["t_s"] < arrived:
            speed = math.hypot(b["x_m"] - a["x_m"], b["y_m"] - a["y_m"]) / (b["t_s"] - a["t_s"])
            clearance = float(room.clearance(np.array([[a["x_m"], a["y_m"]]]))[0])
            margins.append(clearance - speed * stop_s)
    assert len(margins) > 100
    assert min(margins) >= -TRACKING_M
    assert flown.mission.outcome == "reached"
    assert flown.emulator.sim.score()["collisions"] == 0
