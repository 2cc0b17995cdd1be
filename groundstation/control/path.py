"""A designed path: the waypoints the follower flies, its altitude and its cruise speed.

File format (TOML), one `[path]` table, so a scenario file can carry its path too:

    [path]
    waypoints = [[0.5, 0.5], [0.5, 2.5], [2.0, 2.5]]   # [x, y] in metres, room frame, in order
    altitude_m = 1.2                                    # flight altitude above the floor [m]
    speed_mps = 0.3                                     # cruise speed along the path [m/s]

The room frame is that of docs/frames.md (origin at the centre of tile (0, 0), x and y on the
floor). The first waypoint is the start, the last the goal. `altitude_m` and `speed_mps` may
be left out and keep the defaults below.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from groundstation.config import build, read_toml, require
from groundstation.errors import ConfigError


@dataclass(frozen=True, slots=True)
class WaypointPath:
    """Waypoints [x, y] in metres (room frame), the altitude and the cruise speed."""

    waypoints: tuple[tuple[float, float], ...]
    altitude_m: float = 1.2
    speed_mps: float = 0.3

    def __post_init__(self) -> None:
        require(len(self.waypoints) >= 1, "waypoints", "needs at least one [x, y]")
        for i, (x, y) in enumerate(self.waypoints):
            require(math.isfinite(x) and math.isfinite(y), f"waypoints[{i}]", "must be finite")
        require(math.isfinite(self.altitude_m) and self.altitude_m > 0, "altitude_m",
                "must be positive")
        require(math.isfinite(self.speed_mps) and self.speed_mps > 0, "speed_mps",
                "must be positive")


def load_path(file: str | Path) -> WaypointPath:
    """Read the `[path]` table of a TOML file; a bad file is a `ConfigError` naming file and key."""
    doc = read_toml(file)
    if "path" not in doc:
        raise ConfigError(f"{file}: no [path] table")
    return build(WaypointPath, doc["path"], source=str(file), where="path")
