"""What an AR.Drone 2.0 is configured with, and where: its ports and its flight limits.

Ports (spec `ardrone-protocol.md`, ARDroneLib config.h): navdata on UDP 5554, video on TCP
5555, AT commands on UDP 5556, i.e. `PORT_BASE` (5550) plus an offset each.

Flight limits, what a PCMD value of 1 means (spec §4): tilt = roll or pitch x
`euler_angle_max`, vertical speed = gaz x `control_vz_max`, yaw rate = yaw x `control_yaw`;
the altitude is held below `altitude_max`. `outdoor` picks the drone's outdoor limit set and
`flight_without_shell` the outdoor hull. The ground station sends them at connect
(`limit_configs`, the flags first: on the drone, switching `outdoor` copies the indoor or
outdoor set over the limits, so the limits must come after it); the emulator reads the same
CONFIGs back (`with_config`). Pure: values and text only.

Defaults are the SDK 2.0's indoor defaults (ARDroneLib config_keys.h), the limits at which
eq. (1) describes the drone; the accepted ranges are the Developer Guide's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

from groundstation.config import require
from groundstation.link.ardrone.at import Config, config

PORT_BASE = 5550
NAVDATA_OFFSET = 4
VIDEO_OFFSET = 5
AT_OFFSET = 6
VIDEO_CHANNEL_FRONT = 0  # video:video_channel; the 2.0 has no other (1.0's picture-in-picture)
VIDEO_CHANNEL_BOTTOM = 1

EULER_ANGLE_MAX_RAD = 0.52  # 30 degrees; the Guide calls more unreliable
CONTROL_VZ_RANGE_MMPS = (200.0, 2000.0)
CONTROL_YAW_RANGE_RADPS = (0.7, 6.11)  # 40 to 350 degrees/s
ALTITUDE_MAX_RANGE_MM = (500, 100_000)  # the 2.0 accepts up to 100 m


@dataclass(frozen=True, slots=True)
class ArdroneLimits:
    """`control:*` flight limits, in the units the drone uses (radians, mm/s, rad/s, mm)."""

    euler_angle_max_rad: float = 0.2094  # 12 degrees: full roll / pitch command
    control_vz_max_mmps: float = 700.0  # full gaz command
    control_yaw_radps: float = 1.745  # 100 degrees/s: full yaw command
    altitude_max_mm: int = 3000
    outdoor: bool = False
    flight_without_shell: bool = False

    def __post_init__(self) -> None:
        require(_within(self.euler_angle_max_rad, (0.0, EULER_ANGLE_MAX_RAD))
                and self.euler_angle_max_rad != 0, "euler_angle_max_rad",
                f"must be in (0, {EULER_ANGLE_MAX_RAD}] rad")
        require(_within(self.control_vz_max_mmps, CONTROL_VZ_RANGE_MMPS), "control_vz_max_mmps",
                f"must be in [{CONTROL_VZ_RANGE_MMPS[0]:g}, {CONTROL_VZ_RANGE_MMPS[1]:g}] mm/s")
        require(_within(self.control_yaw_radps, CONTROL_YAW_RANGE_RADPS), "control_yaw_radps",
                f"must be in [{CONTROL_YAW_RANGE_RADPS[0]}, {CONTROL_YAW_RANGE_RADPS[1]}] rad/s")
        require(_within(self.altitude_max_mm, ALTITUDE_MAX_RANGE_MM), "altitude_max_mm",
                f"must be in [{ALTITUDE_MAX_RANGE_MM[0]}, {ALTITUDE_MAX_RANGE_MM[1]}] mm")

    def describe(self) -> str:
        return (f"euler_angle_max {self.euler_angle_max_rad:g} rad, control_vz_max "
                f"{self.control_vz_max_mmps:g} mm/s, control_yaw {self.control_yaw_radps:g} "
                f"rad/s, altitude_max {self.altitude_max_mm} mm, outdoor {self.outdoor}, "
                f"flight_without_shell {self.flight_without_shell}")


def _within(value: float, bounds: tuple[float, float]) -> bool:
    return math.isfinite(value) and bounds[0] <= value <= bounds[1]


# CONFIG key -> ArdroneLimits field, in the order they are sent (flags first, see above).
LIMIT_KEYS: dict[str, str] = {
    "control:outdoor": "outdoor",
    "control:flight_without_shell": "flight_without_shell",
    "control:euler_angle_max": "euler_angle_max_rad",
    "control:control_vz_max": "control_vz_max_mmps",
    "control:control_yaw": "control_yaw_radps",
    "control:altitude_max": "altitude_max_mm",
}


def limit_configs(limits: ArdroneLimits) -> list[Config]:
    """The CONFIGs that set `limits` on the drone."""
    return [config(key, getattr(limits, name)) for key, name in LIMIT_KEYS.items()]


def with_config(limits: ArdroneLimits, key: str, value: str) -> ArdroneLimits | None:
    """`limits` with the CONFIG `key` = `value` applied (the drone's reading of the text), or
    None when `key` is a limit but `value` is not a valid one. A key that is not a limit
    leaves `limits` as it is."""
    name = LIMIT_KEYS.get(key)
    if name is None:
        return limits
    kinds = {f.name: f.type for f in fields(ArdroneLimits)}
    parsed: bool | int | float
    try:
        if kinds[name] == "bool":
            if value not in ("TRUE", "FALSE"):
                return None
            parsed = value == "TRUE"
        elif kinds[name] == "int":
            parsed = int(value)
        else:
            parsed = float(value)
    except ValueError:
        return None
    try:
        changed: ArdroneLimits = replace(limits, **{name: parsed})  # type: ignore[arg-type]
        return changed
    except ValueError:  # FieldError: outside the accepted range
        return None
