"""Scenarios: a room, its obstacles (known or to be sensed), the mission, and parameters.

The stable TOML format is described in docs/scenario-format.md. `load_scenario` reads one
file and rejects anything malformed with a `ConfigError` naming the file, the key and the
problem: unknown or missing keys, wrong types, non-positive sizes, an empty room, a start or
goal outside the room or closer than the safety margin to an obstacle or a wall. Sizes are
bounded as an indoor flight's are (a room's side and an obstacle's up to `MAX_SIZE_M`,
coordinates within `MAX_COORDINATE_M`, the altitude up to `MAX_ALTITUDE_M`), so that a typo
(1e9 m) is an error and never a grid of 74 GiB.

A scenario may also list several vehicles (`[[vehicles]]`, each its own start and goal on its
own ports in one emulated room) and moving obstacles (`[[moving_obstacles]]`, boxes that walk
a polyline); `Scenario.for_vehicle` is the one-vehicle view of such a room.

Tables that belong to other components (`[sim]`, `[localization]`, `[control]`,
`[runtime]`) are kept raw in `Scenario.tables`; those components validate them.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any

from groundstation.config import build, read_config, read_toml, require
from groundstation.errors import ConfigError
from groundstation.planning.geometry import Point
from groundstation.planning.params import PlannerParams

# Top-level tables of a scenario that other components read and validate.
FOREIGN_TABLES = ("sim", "localization", "control", "plant", "runtime")
_OWN_KEYS = ("name", "room", "mission", "sensing", "obstacles", "moving_obstacles", "vehicles",
             "planner")
VEHICLE_PROTOCOLS = ("mavlink", "ardrone")  # sim_bridge.protocols.PROTOCOLS
VEHICLE_AUTOPILOTS = ("ardupilot", "px4", "generic")  # sim_bridge.config.AUTOPILOTS
MAX_OBSTACLE_SPEED_MPS = 5.0  # a person running indoors; a typo (50 m/s) is an error
_VEHICLE_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")  # it is part of zenoh keys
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
class MovingObstacle:
    """A floor-to-ceiling box whose centre walks `path` (room frame, metres) at `speed_mps`,
    from `start_s` of simulated time; before it, at the first point. `loop`: the path is
    closed (last point back to the first) and walked for ever; otherwise once, then it stays
    at the last point. Unknown to the planner: only the range sensor sees it."""

    path: tuple[tuple[float, float], ...]
    width_m: float
    depth_m: float
    speed_mps: float
    loop: bool = False
    start_s: float = 0.0

    def __post_init__(self) -> None:
        require(len(self.path) >= 2, "path", "needs at least 2 points [x, y]")
        for x_m, y_m in self.path:
            _require_coordinates(path=x_m)
            _require_coordinates(path=y_m)
        require(any(p != self.path[0] for p in self.path), "path", "must not be one point")
        _require_size("width_m", self.width_m)
        _require_size("depth_m", self.depth_m)
        require(0 < self.speed_mps <= MAX_OBSTACLE_SPEED_MPS, "speed_mps",
                f"must be positive and at most {MAX_OBSTACLE_SPEED_MPS:g} m/s")
        require(self.start_s >= 0, "start_s", "must not be negative")

    def centre_at(self, t_s: float) -> tuple[float, float]:
        """Where its centre is at simulated time t_s: `speed * (t - start_s)` along the path
        (closed and walked round again when it loops; held at the last point when not)."""
        points = list(self.path) + ([self.path[0]] if self.loop else [])
        segments = list(itertools.pairwise(points))
        lengths = [math.dist(a, b) for a, b in segments]
        travelled = self.speed_mps * max(0.0, t_s - self.start_s)
        travelled = travelled % sum(lengths) if self.loop else min(travelled, sum(lengths))
        for (a, b), length in zip(segments, lengths, strict=True):
            if travelled <= length and length > 0:
                f = travelled / length
                return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
            travelled -= length
        return points[-1]


@dataclass(frozen=True, slots=True)
class VehicleSpec:
    """One of several vehicles in the room: its own start and goal, protocol and ports.

    `protocol` absent: the emulator's `--protocol`. `system_id` (MAVLink) and `port_base`
    (AR.Drone) absent: given by the emulator (file order: 1, 2, ...; its command line's port
    base plus a stride). `autopilot` absent: the emulator's `--autopilot`, else the
    `[sim.mavlink]` personality. `solid = false` makes a ghost that nothing sees or hits (a
    benchmark of many vehicles over one mission)."""

    name: str
    start: tuple[float, float]
    goal: tuple[float, float]
    protocol: str | None = None  # None: the emulator's --protocol
    autopilot: str | None = None
    system_id: int | None = None
    port_base: int | None = None
    solid: bool = True

    def __post_init__(self) -> None:
        require(_VEHICLE_NAME.fullmatch(self.name) is not None, "name",
                "must be 1-32 letters, digits, '_' or '-' (it is part of zenoh keys)")
        require(self.protocol is None or self.protocol in VEHICLE_PROTOCOLS, "protocol",
                f"must be one of {', '.join(VEHICLE_PROTOCOLS)}")
        require(self.autopilot is None or self.autopilot in VEHICLE_AUTOPILOTS, "autopilot",
                f"must be one of {', '.join(VEHICLE_AUTOPILOTS)}")
        require(self.system_id is None or 1 <= self.system_id <= 254, "system_id",
                "must be in 1..254")
        require(self.port_base is None or 1 <= self.port_base <= 65000, "port_base",
                "must be in 1..65000")
        require(self.autopilot is None or self.protocol != "ardrone", "autopilot",
                "is a MAVLink personality: not with protocol = \"ardrone\"")
        require(self.system_id is None or self.protocol != "ardrone", "system_id",
                "is a MAVLink system id: not with protocol = \"ardrone\"")
        require(self.port_base is None or self.protocol != "mavlink", "port_base",
                "is an AR.Drone port base: not with protocol = \"mavlink\"")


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
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    vehicles: tuple[VehicleSpec, ...] = ()  # empty: the one vehicle of `mission`

    def for_vehicle(self, vehicle: VehicleSpec) -> Scenario:
        """This room as `vehicle` flies it: its start and goal are the mission's."""
        mission = Mission(vehicle.start, vehicle.goal, self.mission.altitude_m)
        return replace(self, mission=mission)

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
    obstacles = tuple(
        build(Obstacle, table, source=source, where=f"obstacles[{i}]")
        for i, table in enumerate(_array_of_tables(data, "obstacles", source))
    )
    moving = tuple(
        build(MovingObstacle, table, source=source, where=f"moving_obstacles[{i}]")
        for i, table in enumerate(_array_of_tables(data, "moving_obstacles", source))
    )
    vehicles = tuple(
        build(VehicleSpec, table, source=source, where=f"vehicles[{i}]")
        for i, table in enumerate(_array_of_tables(data, "vehicles", source))
    )
    tables: dict[str, Mapping[str, Any]] = {}
    for key in FOREIGN_TABLES:
        if key in data:
            if not isinstance(data[key], Mapping):
                raise ConfigError(f"{source}: [{key}] must be a table")
            tables[key] = MappingProxyType(dict(data[key]))
    scenario = Scenario(name, room, mission, sensing, obstacles, planner, source,
                        MappingProxyType(tables), moving, vehicles)
    _check_geometry(scenario)
    _check_moving(scenario)
    _check_vehicles(scenario)
    return scenario


def _array_of_tables(data: Mapping[str, Any], key: str, source: str) -> list[Any]:
    raw = data.get(key, [])
    if not isinstance(raw, list):
        raise ConfigError(f"{source}: key {key!r}: expected an array of tables ([[{key}]])")
    return raw


def _check_geometry(scenario: Scenario) -> None:
    """Cross-table checks: obstacles in the room, start and goal in free space, sensing range."""
    source, room = scenario.source, scenario.room
    for i, obstacle in enumerate(scenario.obstacles):
        if (obstacle.x_m >= room.x_max_m or obstacle.x_m + obstacle.width_m <= room.x_min_m
                or obstacle.y_m >= room.y_max_m
                or obstacle.y_m + obstacle.depth_m <= room.y_min_m):
            raise ConfigError(f"{source}: [obstacles[{i}]] lies entirely outside the room")
    for key in ("start", "goal"):
        _check_free(scenario, f"[mission] {key}", getattr(scenario.mission, key))
    least_range_m = scenario.planner.safety_margin_m + scenario.planner.step_m
    if scenario.unknown_obstacles and scenario.sensing.range_m <= least_range_m:
        raise ConfigError(
            f"{source}: [sensing] range_m: must exceed planner.safety_margin_m + "
            f"planner.step_m = {least_range_m} m, or an obstacle could be inside its safety region "
            "before it is seen"
        )


def _check_free(scenario: Scenario, key: str, point: Point) -> None:
    """A start or goal: in the room, out of every wall's and fixed obstacle's safety region."""
    room, margin = scenario.room, scenario.planner.safety_margin_m
    where = f"{scenario.source}: {key}: ({point[0]}, {point[1]})"
    if not room.contains(point):
        raise ConfigError(f"{where} is outside the room")
    wall_gap_m = min(point[0] - room.x_min_m, room.x_max_m - point[0],
                     point[1] - room.y_min_m, room.y_max_m - point[1])
    if wall_gap_m < margin:
        raise ConfigError(f"{where} is within planner.safety_margin_m = {margin} m of a wall")
    for i, obstacle in enumerate(scenario.obstacles):
        if obstacle.distance_m(point) < margin:
            raise ConfigError(f"{where} is inside the safety region of obstacles[{i}] "
                              f"(closer than planner.safety_margin_m = {margin} m)")


def _check_moving(scenario: Scenario) -> None:
    """Every point of a moving obstacle's path in the room (it walks between them)."""
    for i, moving in enumerate(scenario.moving_obstacles):
        for k, point in enumerate(moving.path):
            if not scenario.room.contains(point):
                raise ConfigError(f"{scenario.source}: [moving_obstacles[{i}]] path[{k}]: "
                                  f"({point[0]}, {point[1]}) is outside the room")


def _check_vehicles(scenario: Scenario) -> None:
    """Each vehicle's start and goal free; names, system ids and port bases unique; starts
    farther apart than two safety margins (two drones cannot take off in one place)."""
    source, margin = scenario.source, scenario.planner.safety_margin_m
    for key in ("name", "system_id", "port_base"):
        seen: dict[object, int] = {}
        for i, vehicle in enumerate(scenario.vehicles):
            value = getattr(vehicle, key)
            if value is not None and value in seen:
                raise ConfigError(f"{source}: [vehicles[{i}]] {key}: {value!r} is already "
                                  f"vehicles[{seen[value]}]'s")
            seen[value] = i
    for i, vehicle in enumerate(scenario.vehicles):
        for key in ("start", "goal"):
            _check_free(scenario, f"[vehicles[{i}]] {key}", getattr(vehicle, key))
        for j, other in enumerate(scenario.vehicles[:i]):
            gap_m = math.dist(vehicle.start, other.start)
            if vehicle.solid and other.solid and gap_m <= 2 * margin:
                raise ConfigError(
                    f"{source}: [vehicles[{i}]] start: {gap_m:.3f} m from vehicles[{j}]'s "
                    f"(must be more than 2 x planner.safety_margin_m = {2 * margin} m)")
