"""The flight modes of the emulated ArduCopter and PX4, as their HEARTBEAT carries them.

The numbers are pymavlink's own tables (`mavutil.mode_mapping_acm`: ArduCopter's mode
numbers; `mavutil.px4_map`: PX4's base mode flags, main mode and sub mode, custom_mode =
main << 16 | sub << 24), so every client that decodes a real vehicle's mode decodes these.
Each mode says what the emulated autopilot does in it (`Kind`) and whether it needs a
position estimate.

base_mode: ArduCopter sets CUSTOM_MODE_ENABLED, STABILIZE_ENABLED and MANUAL_INPUT_ENABLED
always and GUIDED_ENABLED in its position-controlled modes; PX4 the flags of `px4_map`;
both add SAFETY_ARMED when armed.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink


class Kind(enum.Enum):
    """What the autopilot flies in a mode."""

    MANUAL = "manual"  # sticks straight to the plant (its climb-rate input holds the height)
    POSITION = "position"  # sticks are velocity demands; centred, it brakes and holds
    HOLD = "hold"  # it brakes and holds; sticks ignored
    SETPOINT = "setpoint"  # SET_POSITION_TARGET_LOCAL_NED; sticks ignored
    TAKEOFF = "takeoff"  # climbs to the take-off height, then holds (PX4 AUTO.TAKEOFF)
    LAND = "land"  # descends and disarms on the floor


@dataclass(frozen=True, slots=True)
class Mode:
    name: str
    custom_mode: int
    base_flags: int  # HEARTBEAT base_mode, SAFETY_ARMED not included
    kind: Kind
    needs_position: bool
    position_fallback: str | None = None  # flown instead while there is no position (PX4)


_ACM = {name: number for number, name in mavutil.mode_mapping_acm.items()}
_ACM_BASE = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
             | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)


def _copter(name: str, kind: Kind, needs_position: bool) -> Mode:
    guided = mavlink.MAV_MODE_FLAG_GUIDED_ENABLED if needs_position else 0
    return Mode(name, _ACM[name], _ACM_BASE | guided, kind, needs_position)


def px4_custom_mode(main: int, sub: int) -> int:
    return (main << 16) | (sub << 24)


def _px4(name: str, table_name: str, kind: Kind, needs_position: bool,
         fallback: str | None = None) -> Mode:
    base, main, sub = mavutil.px4_map[table_name]
    return Mode(name, px4_custom_mode(main, sub), base, kind, needs_position, fallback)


ARDUCOPTER_MODES = (
    _copter("STABILIZE", Kind.MANUAL, False),
    _copter("ALT_HOLD", Kind.MANUAL, False),
    _copter("GUIDED", Kind.SETPOINT, True),
    _copter("LOITER", Kind.POSITION, True),
    _copter("POSHOLD", Kind.POSITION, True),
    _copter("BRAKE", Kind.HOLD, True),
    _copter("LAND", Kind.LAND, False),
)
PX4_MODES = (
    _px4("MANUAL", "MANUAL", Kind.MANUAL, False),
    _px4("STABILIZED", "STABILIZED", Kind.MANUAL, False),
    _px4("ALTCTL", "ALTCTL", Kind.MANUAL, False),
    _px4("POSCTL", "POSCTL", Kind.POSITION, True, fallback="ALTCTL"),
    _px4("OFFBOARD", "OFFBOARD", Kind.SETPOINT, True),
    _px4("AUTO.TAKEOFF", "TAKEOFF", Kind.TAKEOFF, True),
    _px4("AUTO.LOITER", "LOITER", Kind.HOLD, True),
    _px4("AUTO.LAND", "LAND", Kind.LAND, False),
)
