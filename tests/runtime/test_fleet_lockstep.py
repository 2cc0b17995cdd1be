"""Several drones in one room, in lockstep: each its own ground station (FlightRuntime and
FlightCore) on its own loopback link to its SimDrone of one Fleet, their states and paths
passed to each other through the in-process bus as over zenoh (runtime/fleet_flight.py,
sim_bridge/fleet_lockstep.py). Scored on the emulator's truth."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path
from typing import Any, ClassVar

import pytest

from groundstation.ports import JsonObject
from groundstation.runtime.fleet_flight import VehicleFlight, fly_fleet
from groundstation.runtime.flight_loop import TickView
from groundstation.runtime.memory_bus import MemoryBus
from groundstation.runtime.setup import load_setup
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.fleet_lockstep import LockstepFleet
from tests.support.paths import CONFIGS
from tests.support.rooms import SQUARE_ROOM

SAFETY_MARGIN_M = 0.25
RADIUS_M = 0.2  # every vehicle's disc (sim disc_radius_m), and its body radius


def fly(path: Path, tmp_path: Path, *, bus: type[MemoryBus] = MemoryBus,
        on_tick: Any = None) -> tuple[list[VehicleFlight], dict[str, Any], LockstepFleet]:
    setup = load_setup(path)

    async def run() -> tuple[list[VehicleFlight], dict[str, Any], LockstepFleet]:
        async with LockstepFleet(setup.scenario,
                                 sim_config_from_scenario(setup.scenario)) as fleet:
            flights = await fly_fleet(setup, fleet, out=tmp_path, on_tick=on_tick,
                                      bus=bus(fleet.clock.now_s))
        return flights, fleet.score(), fleet

    return asyncio.run(run())


class RecordingBus(MemoryBus):
    """The in-process bus, keeping what each vehicle publishes on its `moving` key."""

    moving: ClassVar[dict[str, list[JsonObject]]] = {}  # one bus per flight: reset first

    def publish(self, key: str, payload: JsonObject) -> None:
        if key.endswith("/moving"):
            self.moving.setdefault(str(payload["vehicle"]), []).append(payload)
        super().publish(key, payload)


@pytest.mark.realtime
def test_two_drones_swap_places_head_on(tmp_path: Path) -> None:
    RecordingBus.moving = {}
    flights, score, _ = fly(CONFIGS / "two_drones_swap.toml", tmp_path, bus=RecordingBus)
    assert [(f.name, f.core.outcome) for f in flights] == [("alpha", "reached"),
                                                           ("bravo", "reached")]
    assert score["collisions"] == 0, score
    assert score["min_vehicle_separation_m"] >= 2 * RADIUS_M + SAFETY_MARGIN_M
    # They met: someone gave way (re-planned around the other's prediction).
    assert any(p.reason == "traffic" for f in flights for p in f.core.navigator.paths)
    assert (tmp_path / "alpha" / "flight.jsonl").is_file()
    # Each published the other as it tracked it, predicted over the horizon; bravo, the last
    # to land, once empty after alpha had landed (a vehicle on the ground is no obstacle).
    for own, other in (("alpha", "bravo"), ("bravo", "alpha")):
        payloads = RecordingBus.moving[own]
        tracked = [o for p in payloads for o in p["objects"]]  # type: ignore[attr-defined]
        assert {o["key"] for o in tracked} == {f"peer:{other}"}
        assert all(o["prediction"][-1]["ahead_s"] == 3.0 for o in tracked)
    assert RecordingBus.moving["bravo"][-1]["objects"] == []


@pytest.mark.realtime
def test_four_drones_cross_the_centre(tmp_path: Path) -> None:
    flights, score, _ = fly(CONFIGS / "four_drones_cross.toml", tmp_path)
    assert all(f.core.reached for f in flights), [f.summary() for f in flights]
    assert score["collisions"] == 0, score
    assert score["min_vehicle_separation_m"] >= 2 * RADIUS_M


SILENT = SQUARE_ROOM.format(name="silent_peer") + """
[[vehicles]]
name = "alpha"
start = [0.5, 0.5]
goal = [3.0, 3.0]
[[vehicles]]
name = "bravo"
start = [1.75, 2.35]
goal = [1.75, 1.75]
"""


class SilencedBravo(MemoryBus):
    """The in-process bus, but bravo goes silent once it hovers at its goal (on alpha's
    direct route): nothing of it is heard after its first `hover` state."""

    silent = False

    def publish(self, key: str, payload: JsonObject) -> None:
        if key.startswith("groundstation/bravo/"):
            self.silent = self.silent or payload.get("phase") == "hover"
            if self.silent:
                return
        super().publish(key, payload)


@pytest.mark.realtime
def test_a_peer_that_falls_silent_is_avoided_at_its_last_known_place(tmp_path: Path) -> None:
    scenario = tmp_path / "silent.toml"
    scenario.write_text(SILENT)
    seen: list[tuple[float, float, float, Any]] = []  # alpha: now, x, y, bravo as predicted

    def watch(name: str, view: TickView) -> None:
        estimate, snapshot = view.snapshot.estimate, view.snapshot
        bravo = [t.obstacle for t in snapshot.moving if t.obstacle.key == "peer:bravo"]
        if name == "alpha" and estimate is not None and bravo:
            seen.append((snapshot.now_s, estimate.x_m, estimate.y_m, bravo[0]))

    flights, score, fleet = fly(scenario, tmp_path, bus=SilencedBravo, on_tick=watch)
    assert flights[0].core.outcome == "reached" and score["collisions"] == 0, score
    last = seen[-1][3]  # bravo as alpha last knew it: where it hovered
    assert math.hypot(last.x_m - 1.75, last.y_m - 1.75) < 0.15
    # Alpha's true track kept clear of that place, long after bravo had fallen silent (it
    # landed there: nothing but the ground station's memory of it was in the way).
    track = [p for p in fleet.fleet.drones[0].trajectory() if p.z_m > 0.8]
    nearest = min(track, key=lambda p: math.hypot(p.x_m - last.x_m, p.y_m - last.y_m))
    assert math.hypot(nearest.x_m - last.x_m, nearest.y_m - last.y_m) >= (
        RADIUS_M + 0.25 + SAFETY_MARGIN_M - 0.1)
    closest = min(seen, key=lambda s: math.hypot(s[1] - last.x_m, s[2] - last.y_m))
    assert closest[0] - closest[3].seen_s > 1.0  # silent by then, and still avoided
