"""The emulated autopilot's parameters: a small, real set per personality, persisted per run.

Each personality carries the names, storage types, defaults and units its firmware uses for
the settings a ground station meets (the failsafe timeouts, who is the ground station, the
external-vision set-up, the speed limits). Values are floats, as MAVLink carries them; an
integer parameter holds a whole number.

Setting follows the real firmwares: neither enforces the documented range on a MAVLink set
(the range is metadata for the ground station's editor). An integer value is rounded as
ArduPilot's `AP_Param::set_float` does (truncated after a 0.01 nudge away from zero) and
clamped to its storage type, a float one is stored as a C float; a non-finite value or an
unknown name is refused. The wire protocol is `sim_bridge.mavlink.param_protocol`.

Each personality boots with a preset applied over the firmware defaults, as ArduPilot SITL
and PX4 SITL boot with their defaults files: `indoor` (the default) is the set-up a vehicle
flying on the ground station's tile fixes needs (`INDOOR`: vision as the position source, the
GCS failsafe landing), `firmware` none. A spec's `default` stays the firmware's, so the docs
and a ground station's editor show what a user changes on a real vehicle.

With a `store_path`, every value that differs from its boot value (the preset's, else the
firmware default) is written there as JSON on each change, and read back at start over the
preset: the emulator's EEPROM for one run directory.
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT_LIMITS = {INT8: (-(2**7), 2**7 - 1), INT16: (-(2**15), 2**15 - 1),
              INT32: (-(2**31), 2**31 - 1)}
PARAM_ID_LEN = 16  # PARAM_VALUE.param_id: 16 chars, NUL-padded


class ParameterError(ValueError):
    """A set the firmware would not do (unknown name, non-finite value)."""


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter as the firmware defines it."""

    name: str
    param_type: int  # MAV_PARAM_TYPE_*
    default: float
    min: float
    max: float
    unit: str
    meaning: str

    def __post_init__(self) -> None:
        assert len(self.name) <= PARAM_ID_LEN, self.name
        assert self.min <= self.default <= self.max, self.name


# ArduCopter 4.5 (Parameters.cpp, AP_NavEKF3, AP_VisualOdom, AC_WPNav): firmware defaults.
ARDUPILOT = (
    ParamSpec("SYSID_THISMAV", INT16, 1, 1, 255, "", "this vehicle's MAVLink system id"),
    ParamSpec("SYSID_MYGCS", INT16, 255, 1, 255, "",
        "the ground station's system id: the only one whose sticks and heartbeats count"),
    ParamSpec("FS_GCS_ENABLE", INT8, 0, 0, 7, "",
        "GCS heartbeat failsafe: 0 off, 1 RTL, 3 SmartRTL or RTL, 4 SmartRTL or land, "
        "5 land, 6 DO_LAND_START or RTL, 7 brake or land"),
    ParamSpec("FS_GCS_TIMEOUT", REAL32, 5, 2, 120, "s",
        "GCS heartbeat silence before the GCS failsafe triggers"),
    ParamSpec("FS_THR_ENABLE", INT8, 1, 0, 7, "",
        "RC (throttle) failsafe action: 0 off, 1 RTL, 3 land"),
    ParamSpec("GUID_TIMEOUT", REAL32, 3, 0.1, 5, "s",
        "a GUIDED velocity or acceleration target not refreshed for this long stops the vehicle"),
    ParamSpec("WPNAV_SPEED", REAL32, 1000, 10, 2000, "cm/s", "horizontal speed in auto and guided"),
    ParamSpec("WPNAV_SPEED_UP", REAL32, 250, 10, 1000, "cm/s", "climb speed in auto and guided"),
    ParamSpec("WPNAV_SPEED_DN", REAL32, 150, 10, 500, "cm/s", "descent speed in auto and guided"),
    ParamSpec("LOIT_SPEED", REAL32, 1250, 20, 3500, "cm/s", "maximum horizontal speed in LOITER"),
    ParamSpec("PILOT_SPEED_UP", INT16, 250, 50, 500, "cm/s", "maximum pilot climb rate (ALT_HOLD)"),
    ParamSpec("LAND_SPEED", INT16, 50, 30, 200, "cm/s", "final descent speed when landing"),
    ParamSpec("PILOT_TKOFF_ALT", REAL32, 0, 0, 1000, "cm", "pilot take-off height (0: throttle)"),
    ParamSpec("PILOT_THR_BHV", INT16, 0, 0, 7, "",
        "throttle behaviour bits: 1 feedback from mid stick, 2 high throttle cancels landing, "
        "4 disarm on land detection"),
    ParamSpec("ANGLE_MAX", INT16, 3000, 1000, 8000, "cdeg", "maximum lean angle"),
    ParamSpec("AHRS_EKF_TYPE", INT8, 3, 0, 11, "", "attitude and position estimator: 3 EKF3"),
    ParamSpec("EK3_SRC1_POSXY", INT8, 3, 0, 6, "",
        "EKF3 horizontal position source: 0 none, 3 GPS, 4 beacon, 6 ExternalNav"),
    ParamSpec("EK3_SRC1_VELXY", INT8, 3, 0, 7, "",
        "EKF3 horizontal velocity source: 0 none, 3 GPS, 5 optical flow, 6 ExternalNav"),
    ParamSpec("EK3_SRC1_POSZ", INT8, 1, 0, 6, "",
        "EKF3 vertical position source: 1 baro, 2 range finder, 3 GPS, 6 ExternalNav"),
    ParamSpec("EK3_SRC1_VELZ", INT8, 3, 0, 6, "", "EKF3 vertical velocity source: 0 none, 3 GPS, "
        "6 ExternalNav"),
    ParamSpec("EK3_SRC1_YAW", INT8, 1, 0, 8, "",
        "EKF3 yaw source: 1 compass, 2 GPS, 3 GPS with compass fallback, 6 ExternalNav, 8 GSF"),
    ParamSpec("VISO_TYPE", INT8, 0, 0, 3, "", "visual odometry camera: 0 none, 1 MAVLink"),
    ParamSpec("VISO_DELAY_MS", INT16, 10, 0, 250, "ms", "visual odometry latency"),
    ParamSpec("ARMING_CHECK", INT32, 1, 0, 2**20, "", "pre-arm checks: 1 all, 0 none, else bits"),
)

# PX4 v1.14 (commander, mc_pos_control, ekf2, mavlink module params): firmware defaults.
PX4 = (
    ParamSpec("MAV_SYS_ID", INT32, 1, 1, 250, "", "this vehicle's MAVLink system id"),
    ParamSpec("MAV_COMP_ID", INT32, 1, 1, 250, "", "this autopilot's MAVLink component id"),
    ParamSpec("COM_DL_LOSS_T", INT32, 10, 5, 300, "s",
        "ground-station heartbeat silence before the data-link-loss failsafe"),
    ParamSpec("NAV_DLL_ACT", INT32, 0, 0, 6, "",
        "data-link-loss action: 0 off, 1 hold, 2 return, 3 land, 5 terminate, 6 disarm"),
    ParamSpec("COM_RC_LOSS_T", REAL32, 0.5, 0, 35, "s", "manual-control silence before RC loss"),
    ParamSpec("NAV_RCL_ACT", INT32, 2, 0, 6, "",
        "RC-loss action: 0 off, 1 hold, 2 return, 3 land, 5 terminate, 6 disarm"),
    ParamSpec("COM_OF_LOSS_T", REAL32, 1.0, 0, 60, "s",
        "offboard setpoint silence before the offboard-loss failsafe"),
    ParamSpec("COM_OBL_RC_ACT", INT32, 0, 0, 7, "",
        "offboard-loss action: 0 position, 1 altitude, 2 manual, 3 return, 4 land, 5 hold, "
        "6 terminate, 7 disarm"),
    ParamSpec("COM_ARM_WO_GPS", INT32, 1, 0, 1, "", "1: arming allowed without GPS"),
    ParamSpec("MPC_XY_VEL_MAX", REAL32, 12, 0, 20, "m/s", "maximum horizontal speed"),
    ParamSpec("MPC_Z_VEL_MAX_UP", REAL32, 3, 0.5, 8, "m/s", "maximum climb rate"),
    ParamSpec("MPC_Z_VEL_MAX_DN", REAL32, 1.5, 0.5, 4, "m/s", "maximum descent rate"),
    ParamSpec("MPC_LAND_SPEED", REAL32, 0.7, 0.6, 4, "m/s", "landing descent rate"),
    ParamSpec("MIS_TAKEOFF_ALT", REAL32, 2.5, 0, 80, "m", "take-off height above home"),
    ParamSpec("EKF2_EV_CTRL", INT32, 15, 0, 15, "",
        "external vision fusion bits: 1 horizontal position, 2 vertical position, "
        "4 velocity, 8 yaw"),
    ParamSpec("EKF2_HGT_REF", INT32, 1, 0, 3, "",
        "height reference: 0 baro, 1 GPS, 2 range sensor, 3 vision"),
    ParamSpec("EKF2_EV_DELAY", REAL32, 0, 0, 300, "ms", "vision measurement delay"),
)

# The generic emulator's own settings (`[sim.failsafe]`, `[sim.mavlink]`), under its own names.
GENERIC = (
    ParamSpec("SIM_GCS_SYSID", INT32, 255, 1, 255, "", "the only MAVLink sender obeyed"),
    ParamSpec("SIM_HB_TIMEOUT", REAL32, 5, 0.5, 120, "s", "GCS heartbeat silence before landing"),
    ParamSpec("SIM_STICK_TMO", REAL32, 1, 0.1, 60, "s", "MANUAL_CONTROL silence before hovering"),
    ParamSpec("SIM_BATT_LAND", REAL32, 10, 0, 100, "%", "charge below which the vehicle lands"),
)

PERSONALITIES: dict[str, tuple[ParamSpec, ...]] = {
    "ardupilot": ARDUPILOT, "px4": PX4, "generic": GENERIC}

# The indoor vision set-up over the firmware defaults: the values docs/link.md tells a user to
# set on a real vehicle (docs/sim_bridge.md "Parameters" has each one's reason).
INDOOR: dict[str, dict[str, float]] = {
    "ardupilot": {  # ArduPilot's "Non-GPS Position Estimation" page, for VISION_POSITION_ESTIMATE
        "VISO_TYPE": 1,  # MAVLink: without it the fixes are not read at all
        "EK3_SRC1_POSXY": 6,  # ExternalNav: the tile fixes are the position
        "EK3_SRC1_VELXY": 0,  # None: VISION_POSITION_ESTIMATE carries no velocity
        "EK3_SRC1_VELZ": 0,  # None: no GPS indoors (a GPS source fails the pre-arm checks)
        "EK3_SRC1_YAW": 6,  # ExternalNav: the fixes' heading (a compass is unreliable indoors)
        "FS_GCS_ENABLE": 5,  # land when the ground station falls silent
    },
    "px4": {  # PX4's "Using Vision or Motion Capture Systems", v1.14
        "EKF2_EV_CTRL": 9,  # horizontal position and yaw: what the tile fixes measure
        "EKF2_HGT_REF": 0,  # barometer: no GPS indoors
        "NAV_DLL_ACT": 3,  # land when the ground station falls silent ...
        "COM_DL_LOSS_T": 5,  # ... after 5 s (its minimum), as the reliability plan's R5 asks
    },
    "generic": {},
}
PRESETS: dict[str, dict[str, dict[str, float]]] = {"indoor": INDOOR, "firmware": {}}

Subscriber = Callable[[str, float], None]


def stored_value(spec: ParamSpec, value: float) -> float:
    """`value` as the firmware stores it in `spec`'s type; ParameterError if non-finite."""
    if not math.isfinite(value):
        raise ParameterError(f"{spec.name}: {value} is not a number")
    limits = INT_LIMITS.get(spec.param_type)
    if limits is None:  # a float parameter is a C float on the vehicle
        return float(struct.unpack("<f", struct.pack("<f", value))[0])
    nudged = value + (0.01 if value >= 0 else -0.01)  # 2.9999 is meant as 3
    return float(max(limits[0], min(limits[1], math.trunc(nudged))))


class ParameterTable:
    """One vehicle's parameters, in index order (the order PARAM_VALUE numbers them)."""

    def __init__(self, specs: tuple[ParamSpec, ...], store_path: Path | None = None,
                 boot: dict[str, float] | None = None) -> None:
        """`boot`: values over the firmware defaults at start (a preset); unknown names are a
        KeyError."""
        self.specs = specs
        self._index = {s.name: i for i, s in enumerate(specs)}
        self._boot = [s.default for s in specs]
        for name, value in (boot or {}).items():
            i = self._index[name]
            self._boot[i] = stored_value(specs[i], value)
        self._values = list(self._boot)
        self._store_path = store_path
        self._subscribers: list[Subscriber] = []
        if store_path is not None and store_path.exists():
            self._load(store_path)

    @classmethod
    def for_autopilot(cls, name: str, store_path: Path | str | None = None,
                      preset: str = "firmware") -> ParameterTable:
        """The personality's set (`PERSONALITIES`) booted with `preset` (`PRESETS`); KeyError
        for an unknown personality or preset."""
        return cls(PERSONALITIES[name], None if store_path is None else Path(store_path),
                   PRESETS[preset].get(name, {}))

    def __len__(self) -> int:
        return len(self.specs)

    def __iter__(self) -> Iterator[tuple[ParamSpec, float]]:
        return zip(self.specs, self._values, strict=True)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def index(self, name: str) -> int:
        """The parameter's index; KeyError if unknown."""
        return self._index[name]

    def spec(self, name: str) -> ParamSpec:
        return self.specs[self._index[name]]

    def get(self, name: str) -> float:
        return self._values[self._index[name]]

    def set(self, name: str, value: float) -> float:
        """Store `value` (converted as the firmware does) and return the stored value; tell the
        subscribers and persist when it changed. ParameterError if refused."""
        i = self._index.get(name)
        if i is None:
            raise ParameterError(f"unknown parameter {name!r}")
        stored = stored_value(self.specs[i], value)
        if stored != self._values[i]:
            self._values[i] = stored
            self._save()
            for callback in list(self._subscribers):
                callback(name, stored)
        return stored

    def subscribe(self, callback: Subscriber) -> None:
        """`callback(name, value)` after every change (not for a set to the same value)."""
        self._subscribers.append(callback)

    def _load(self, path: Path) -> None:
        saved = json.loads(path.read_text(encoding="utf-8"))
        for name, value in saved.get("values", {}).items():
            if name in self._index:  # a name this personality no longer has is dropped
                i = self._index[name]
                self._values[i] = stored_value(self.specs[i], float(value))

    def _save(self) -> None:
        if self._store_path is None:
            return
        changed = {s.name: v for (s, v), boot in zip(self, self._boot, strict=True)
                   if v != boot}
        tmp = self._store_path.with_name(self._store_path.name + ".tmp")
        tmp.write_text(json.dumps({"values": changed}, indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, self._store_path)  # a crash leaves the old file or the new one
