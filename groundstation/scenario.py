"""Scenarios: a room, its obstacles (known or to be sensed), the mission, and parameters.

The stable TOML format is described in docs/scenario-format.md. `load_scenario` reads one
file and rejects anything malformed with a `ConfigError` naming the file, the key and the
problem: unknown or missing keys, wrong types, non-positive sizes, an empty room, a start or
goal outside the room or closer than the safety margin to an obstacle or a wall. Sizes are
bounded as an indoor flight's are (a room's side and an obstacle's up to `MAX_SIZE_M`,
coordinates within `MAX_COORDINATE_M`, the altitude up to `MAX_ALTITUDE_M`), so that a typo
(1e9 m) is an error and never a grid of 74 GiB.

Tables that belong to other components (`[sim]`, `[localization]`, `[control]`,
`[runtime]`) are kept raw in `Scenario.tables`; those components validate them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from groundstation.config import build, read_config, read_toml, require
from groundstation.errors import ConfigError
from groundstation.planning.geometry import Point
from groundstation.planning.params import PlannerParams

# Top-level tables of a scenario that other components read and validate.
FOREIGN_TABLES = ("sim", "localization", "control", "plant", "runtime")
_OWN_KEYS = ("name", "room", "mission", "sensing", "obstacles", "planner")
MAX_SIZE_M = 100.0  # a room's side, an obstacle's width or depth, the sensing range
MAX_COORDINATE_M = 1000.0  # how far from the room frame's origin anything may be
MAX_ALTITUDE_M = 10.0  # an indoor flight's altitude


def _require_coordinates(**values: float) -> None:
    for key, value in values.items():  # NaN is the loader's to refuse (config.build)
        require(not abs(value) > MAX_COORDINATE_M, key,
                f"must be within +-{MAX_COORDINATE_M:g} m")


def _require_size(key: str, value: float) -> None:
    require(0 < value <= MAX_SIZE_M, key, f"must be positive and at most {MAX_SIZE_M:g} m")


@dataclass(frozen=True, slots=True)
class Room:
    """The walls: the room's extent in the room frame (docs/frames.md), metres."""

    x_min_m: float
    x_max_m: float
    y_min_m: float
    y_max_m: float

    def __post_init__(self) -> None:
        _require_coordinates(x_min_m=self.x_min_m, x_max_m=self.x_max_m,
                             y_min_m=self.y_min_m, y_max_m=self.y_max_m)
        require(self.x_max_m > self.x_min_m, "x_max_m", "must be greater than x_min_m")
        require(self.y_max_m > self.y_min_m, "y_max_m", "must be greater than y_min_m")
        _require_size("x_max_m", self.x_max_m - self.x_min_m)
        _require_size("y_max_m", self.y_max_m - self.y_min_m)

    def contains(self, point: Point) -> bool:
        return (self.x_min_m <= point[0] <= self.x_max_m
                and self.y_min_m <= point[1] <= self.y_max_m)


@dataclass(frozen=True, slots=True)
class Obstacle:
    """An axis-aligned box: lower-left corner (x_m, y_m) and size; `known` before the run."""

    x_m: float
    y_m: float
    width_m: float
    depth_m: float
    known: bool = True

    def __post_init__(self) -> None:
        _require_coordinates(x_m=self.x_m, y_m=self.y_m)
        _require_size("width_m", self.width_m)
        _require_size("depth_m", self.depth_m)

    def distance_m(self, point: Point) -> float:
        """Euclidean distance from `point` to this box (0 inside)."""
        gap_x = max(self.x_m - point[0], 0.0, point[0] - self.x_m - self.width_m)
        gap_y = max(self.y_m - point[1], 0.0, point[1] - self.y_m - self.depth_m)
        return math.hypot(gap_x, gap_y)


@dataclass(frozen=True, slots=True)
class Mission:
    """Where the flight starts and ends (room frame, metres) and at what height."""

    start: tuple[float, float]
    goal: tuple[float, float]
    altitude_m: float = 1.2

    def __post_init__(self) -> None:
        require(0 < self.altitude_m <= MAX_ALTITUDE_M, "altitude_m",
                f"must be positive and at most {MAX_ALTITUDE_M:g} m")


@dataclass(frozen=True, slots=True)
class Sensing:
    """An unknown obstacle becomes known once its raw box is within `range_m` of the agent."""

    range_m: float = 1.0

    def __post_init__(self) -> None:
        _require_size("range_m", self.range_m)


@dataclass(frozen=True)
class Scenario:
    """One scenario file, validated. `source` is the file it came from."""

    name: str
    room: Room
    mission: Mission
    sensing: Sensing
    obstacles: tuple[Obstacle, ...]
    planner: PlannerParams
    source: str
    tables: Mapping[str, Mapping[str, Any]] = field(default_factory=dict, hash=False)

    @property
    def known_obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(o for o in self.obstacles if o.known)

    @property
    def unknown_obstacles(self) -> tuple[Obstacle, ...]:
        return tuple(o for o in self.obstacles if not o.known)

    @property
    def unknown_indices(self) -> tuple[int, ...]:
        """Indices into `obstacles` of the unknown ones, in the order of `unknown_obstacles`."""
        return tuple(i for i, o in enumerate(self.obstacles) if not o.known)


def load_planner_defaults(path: str | Path, base: PlannerParams | None = None) -> PlannerParams:
    """The `[planner]` table of a config file on top of `base` (other tables are ignored)."""
    source = str(path)
    table = read_config(path).get("planner", {})
    return build(PlannerParams, table, source=source, where="planner", base=base)


def load_scenario(path: str | Path, base_planner: PlannerParams | None = None) -> Scenario:
    """Read and validate a scenario file. `base_planner` (default: the built-in defaults) is
    what the file's own `[planner]` table overrides."""
    source = str(path)
    data = read_toml(path)
    unknown = sorted(set(data) - set(_OWN_KEYS) - set(FOREIGN_TABLES))
    if unknown:
        known = ", ".join((*_OWN_KEYS, *FOREIGN_TABLES))
        raise ConfigError(f"{source}: unknown top-level key {unknown[0]!r} (known: {known})")
    for key in ("name", "room", "mission"):
        if key not in data:
            raise ConfigError(f"{source}: missing required key {key!r}")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"{source}: key 'name': expected a non-empty string")
    room = build(Room, data["room"], source=source, where="room")
    mission = build(Mission, data["mission"], source=source, where="mission")
    sensing = build(Sensing, data.get("sensing", {}), source=source, where="sensing")
    planner = build(PlannerParams, data.get("planner", {}), source=source, where="planner",
                    base=base_planner or PlannerParams())
    raw_obstacles = data.get("obstacles", [])
    if not isinstance(raw_obstacles, list):
        raise ConfigError(f"{source}: key 'obstacles': expected an array of tables "
                          "([[obstacles]])")
    obstacles = tuple(
        build(Obstacle, table, source=source, where=f"obstacles[{i}]")
        for i, table in enumerate(raw_obstacles)
    )
    tables: dict[str, Mapping[str, Any]] = {}
    for key in FOREIGN_TABLES:
        if key in data:
            if not isinstance(data[key], Mapping):
                raise ConfigError(f"{source}: [{key}] must be a table")
            tables[key] = MappingProxyType(dict(data[key]))
    scenario = Scenario(name, room, mission, sensing, obstacles, planner, source,
                        MappingProxyType(tables))
    _check_geometry(scenario)
    return scenario


def _check_geometry(scenario: Scenario) -> None:
    """Cross-table checks: obstacles in the room, start and goal in free space, sensing range."""
    source, room, margin = scenario.source, scenario.room, scenario.planner.safety_margin_m
    for i, obstacle in enumerate(scenario.obstacles):
        if (obstacle.x_m >= room.x_max_m or obstacle.x_m + obstacle.width_m <= room.x_min_m
                or obstacle.y_m >= room.y_max_m
                or obstacle.y_m + obstacle.depth_m <= room.y_min_m):
            raise ConfigError(f"{source}: [obstacles[{i}]] lies entirely outside the room")
    for key in ("start", "goal"):
        point: Point = getattr(scenario.mission, key)
        where = f"{source}: [mission] {key}: ({point[0]}, {point[1]})"
        if not room.contains(point):
            raise ConfigError(f"{where} is outside the room")
        wall_gap_m = min(point[0] - room.x_min_m, room.x_max_m - point[0],
                         point[1] - room.y_min_m, room.y_max_m - point[1])
        if wall_gap_m < margin:
            raise ConfigError(f"{where} is within planner.safety_margin_m = {margin} m of a "
                              "wall")
        for i, obstacle in enumerate(scenario.obstacles):
            if obstacle.distance_m(point) < margin:
                raise ConfigError(f"{where} is inside the safety region of obstacles[{i}] "
                                  f"(closer than planner.safety_margin_m = {margin} m)")
    least_range_m = margin + scenario.planner.step_m
    if scenario.unknown_obstacles and scenario.sensing.range_m <= least_range_m:
        raise ConfigError(
            f"{source}: [sensing] range_m: must exceed planner.safety_margin_m + "
            f"planner.step_m = {least_range_m} m, or an obstacle could be inside its safety region "
            "before it is seen"
        )
