"""The scenario format's `[[vehicles]]` and `[[moving_obstacles]]`: read, and every mistake
rejected with one line naming the file, the table and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.errors import ConfigError
from groundstation.scenario import load_scenario
from tests.support.rooms import CROSSING_BOX, SQUARE_ROOM

ROOM = SQUARE_ROOM.format(name="world")

VEHICLES = """
[[vehicles]]
name = "alpha"
start = [0.5, 0.5]
goal = [3.0, 3.0]
autopilot = "px4"
[[vehicles]]
name = "bravo"
start = [3.0, 0.5]
goal = [0.5, 3.0]
protocol = "ardrone"
port_base = 6000
"""


def _load(tmp_path: Path, text: str) -> object:
    """The room plus `text`; a plain key (not a table) goes before every table."""
    path = tmp_path / "world.toml"
    path.write_text(ROOM + text if text.startswith("\n[") else text + ROOM, encoding="utf-8")
    return load_scenario(path)


def test_vehicles_and_moving_obstacles_are_read(tmp_path: Path) -> None:
    scenario = _load(tmp_path, VEHICLES + CROSSING_BOX)
    alpha, bravo = scenario.vehicles  # type: ignore[attr-defined]
    assert (alpha.name, alpha.protocol, alpha.autopilot, alpha.system_id) == (
        "alpha", None, "px4", None)
    assert (bravo.protocol, bravo.port_base, bravo.solid) == ("ardrone", 6000, True)
    (box,) = scenario.moving_obstacles  # type: ignore[attr-defined]
    assert (box.path, box.width_m, box.speed_mps, box.loop, box.start_s) == (
        ((1.5, 0.3), (1.5, 3.2)), 0.2, 0.5, False, 1.0)
    flown = scenario.for_vehicle(bravo)  # type: ignore[attr-defined]
    assert (flown.mission.start, flown.mission.goal) == ((3.0, 0.5), (0.5, 3.0))


@pytest.mark.parametrize(("text", "message"), [
    ("vehicles = 3\n", "key 'vehicles': expected an array of tables ([[vehicles]])"),
    ("moving_obstacles = {}\n",
     "key 'moving_obstacles': expected an array of tables ([[moving_obstacles]])"),
    (VEHICLES.replace("autopilot", "personality"), "[vehicles[0]] unknown key 'personality'"),
    (VEHICLES.replace('"bravo"', '"alpha"'), "[vehicles[1]] name: 'alpha' is already "
     "vehicles[0]'s"),
    (VEHICLES.replace('"bravo"', '"bra vo"'), "[vehicles[1]] name: must be 1-32 letters"),
    (VEHICLES.replace('"ardrone"', '"dji"'), "[vehicles[1]] protocol: must be one of "
     "mavlink, ardrone"),
    (VEHICLES.replace('"px4"', '"betaflight"'), "[vehicles[0]] autopilot: must be one of "),
    (VEHICLES.replace('"px4"', '"px4"\nprotocol = "mavlink"\nport_base = 7000'),
     "[vehicles[0]] port_base: is an AR.Drone port base: not with protocol = \"mavlink\""),
    (VEHICLES.replace("port_base = 6000", "system_id = 3"),
     "[vehicles[1]] system_id: is a MAVLink system id"),
    (VEHICLES.replace('"px4"', '"px4"\nsystem_id = 300'),
     "[vehicles[0]] system_id: must be in 1..254"),
    (VEHICLES.replace("start = [3.0, 0.5]", "start = [5.0, 0.5]"),
     "[vehicles[1]] start: (5.0, 0.5) is outside the room"),
    (VEHICLES.replace("goal = [0.5, 3.0]", "goal = [0.1, 3.0]"),
     "[vehicles[1]] goal: (0.1, 3.0) is within planner.safety_margin_m"),
    (VEHICLES.replace("start = [3.0, 0.5]", "start = [0.7, 0.5]"),
     "[vehicles[1]] start: 0.200 m from vehicles[0]'s (must be more than 2 x "
     "planner.safety_margin_m"),
    (VEHICLES.replace("start = [3.0, 0.5]", "start = 3.0"),
     "key 'vehicles[1].start': expected an array"),
    (CROSSING_BOX.replace("[[1.5, 0.3], [1.5, 3.2]]", "[[1.5, 0.3]]"),
     "[moving_obstacles[0]] path: needs at least 2 points"),
    (CROSSING_BOX.replace("[[1.5, 0.3], [1.5, 3.2]]", "[[1.5, 0.3], [1.5, 0.3]]"),
     "[moving_obstacles[0]] path: must not be one point"),
    (CROSSING_BOX.replace("[1.5, 3.2]]", "[1.5, \"3.2\"]]"),
     "key 'moving_obstacles[0].path[1][1]': expected a number, got str '3.2'"),
    (CROSSING_BOX.replace("[1.5, 3.2]]", "[9.0, 3.2]]"),
     "[moving_obstacles[0]] path[1]: (9.0, 3.2) is outside the room"),
    (CROSSING_BOX.replace("speed_mps = 0.5", "speed_mps = 0"),
     "[moving_obstacles[0]] speed_mps: must be positive and at most 5 m/s"),
    (CROSSING_BOX.replace("speed_mps = 0.5", "speed_mps = 30"),
     "[moving_obstacles[0]] speed_mps: must be positive and at most 5 m/s"),
    (CROSSING_BOX.replace("start_s = 1.0", "start_s = -1"),
     "[moving_obstacles[0]] start_s: must not be negative"),
    (CROSSING_BOX.replace("width_m = 0.2", "width_m = -0.2"),
     "[moving_obstacles[0]] width_m: must be positive and at most 100 m"),
    (CROSSING_BOX.replace("speed_mps = 0.5", ""), "[moving_obstacles[0]] missing required key "
     "'speed_mps'"),
    (CROSSING_BOX.replace("speed_mps = 0.5", "speed_mps = 0.5\nloop = 1"),
     "key 'moving_obstacles[0].loop': expected true or false"),
])
def test_a_bad_table_is_one_clear_error(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        _load(tmp_path, text)
    assert str(caught.value).startswith(f"{tmp_path / 'world.toml'}: ")
    assert message in str(caught.value)
