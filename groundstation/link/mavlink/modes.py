"""The autopilots the MAVLink link flies, as their HEARTBEAT and mode commands show them.

Pure: tables and small functions, no sockets. One `AutopilotProfile` per autopilot family:

- `ARDUPILOT` (MAV_AUTOPILOT_ARDUPILOTMEGA, ArduCopter's mode numbers in `custom_mode`):
  velocity setpoints in GUIDED, sticks in LOITER, LAND to land; NAV_TAKEOFF is accepted in
  GUIDED only, so take-off happens there; indoors its EKF needs an origin
  (SET_GPS_GLOBAL_ORIGIN) before any position mode.
- `PX4` (MAV_AUTOPILOT_PX4, main mode in bits 16-23 of `custom_mode`, sub mode in 24-31):
  setpoints in OFFBOARD (entered only while setpoints already stream), sticks in POSCTL,
  AUTO.LAND to land; NAV_TAKEOFF climbs in AUTO.TAKEOFF and then holds in AUTO.LOITER.
- `GENERIC` (any other autopilot, e.g. `sim_bridge --autopilot generic`): no modes, sticks
  with a signed z.

MANUAL_CONTROL's z convention belongs to the profile (`z_mode`), never to a user setting:
ArduPilot and PX4 read z as throttle 0..1000 (500 = hold), the generic vehicle as a signed
climb command. The names are pymavlink's (`mavutil.mode_string_v10`), the ones MAVProxy and
`mavflightmodes.py` print.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import ZMode

Interface = Literal["setpoint", "manual"]
"""How motion commands go out: velocity setpoints (SET_POSITION_TARGET_LOCAL_NED) or sticks
(MANUAL_CONTROL)."""

PX4_MODE_MASK = 0xFFFF0000  # main and sub mode; the low 16 bits are not part of the mode
Params7 = tuple[float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class Mode:
    """One flight mode: its HEARTBEAT `custom_mode` and its MAV_CMD_DO_SET_MODE parameters."""

    name: str
    custom_mode: int
    set_mode_params: Params7


def ardupilot_mode(name: str) -> Mode:
    """An ArduCopter mode by pymavlink's name (e.g. GUIDED = 4)."""
    number = next(n for n, known in mavutil.mode_mapping_acm.items() if known == name)
    return Mode(name, number, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number, 0, 0, 0, 0, 0))


def px4_mode(name: str, main: int, sub: int = 0) -> Mode:
    """A PX4 mode by main and sub mode (DO_SET_MODE param2 and param3)."""
    return Mode(name, main << 16 | sub << 24,
                (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub, 0, 0, 0, 0))


@dataclass(frozen=True, slots=True)
class AutopilotProfile:
    """What the link needs to know to fly one autopilot family (see the module note)."""

    name: str
    z_mode: ZMode
    setpoint_mode: Mode | None  # where velocity setpoints are obeyed
    manual_mode: Mode | None  # where sticks are obeyed (None: always)
    land_mode: Mode | None  # None: MAV_CMD_NAV_LAND
    takeoff_mode: Mode | None  # switched to before NAV_TAKEOFF (None: the autopilot's own)
    body_frame: int  # SET_POSITION_TARGET_LOCAL_NED frame for body velocities
    stream_before_mode: bool  # setpoints must already stream when the mode is entered
    needs_origin: bool  # position modes need SET_GPS_GLOBAL_ORIGIN (the EKF origin) first
    mode_mask: int = 0xFFFFFFFF  # the bits of custom_mode that name the mode

    @property
    def has_modes(self) -> bool:
        return self.setpoint_mode is not None

    def same_mode(self, custom_mode: int, mode: Mode) -> bool:
        return custom_mode & self.mode_mask == mode.custom_mode & self.mode_mask

    def mode_for(self, interface: Interface) -> Mode | None:
        return self.setpoint_mode if interface == "setpoint" else self.manual_mode


ARDUPILOT = AutopilotProfile(
    name="ArduPilot", z_mode="throttle",
    setpoint_mode=ardupilot_mode("GUIDED"), manual_mode=ardupilot_mode("LOITER"),
    land_mode=ardupilot_mode("LAND"), takeoff_mode=ardupilot_mode("GUIDED"),
    body_frame=mavlink.MAV_FRAME_BODY_OFFSET_NED, stream_before_mode=False, needs_origin=True)
PX4 = AutopilotProfile(
    name="PX4", z_mode="throttle",
    setpoint_mode=px4_mode("OFFBOARD", mavutil.PX4_CUSTOM_MAIN_MODE_OFFBOARD),
    manual_mode=px4_mode("POSCTL", mavutil.PX4_CUSTOM_MAIN_MODE_POSCTL),
    land_mode=px4_mode("LAND", mavutil.PX4_CUSTOM_MAIN_MODE_AUTO,
                       mavutil.PX4_CUSTOM_SUB_MODE_AUTO_LAND),
    takeoff_mode=None, body_frame=mavlink.MAV_FRAME_BODY_NED, stream_before_mode=True,
    needs_origin=False, mode_mask=PX4_MODE_MASK)
GENERIC = AutopilotProfile(
    name="generic", z_mode="signed", setpoint_mode=None, manual_mode=None, land_mode=None,
    takeoff_mode=None, body_frame=mavlink.MAV_FRAME_BODY_NED, stream_before_mode=False,
    needs_origin=False)

_PROFILES = {mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: ARDUPILOT, mavlink.MAV_AUTOPILOT_PX4: PX4}


def profile_for(heartbeat: Any) -> AutopilotProfile:
    """The profile of the autopilot that sent `heartbeat` (GENERIC for any unknown one)."""
    return _PROFILES.get(int(heartbeat.autopilot), GENERIC)


def mode_name(heartbeat: Any) -> str:
    """The flight mode of a vehicle heartbeat, as MAVProxy names it."""
    return str(mavutil.mode_string_v10(heartbeat))


def offers_setpoints(autopilot_version: Any) -> bool:
    """AUTOPILOT_VERSION says the vehicle takes SET_POSITION_TARGET_LOCAL_NED."""
    bit = mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    return bool(autopilot_version.capabilities & bit)


def choose_interface(profile: AutopilotProfile, wanted: Interface | Literal["auto"],
                     setpoints_offered: bool | None) -> Interface:
    """The control interface for this vehicle; `ValueError` saying why one cannot be used.

    `setpoints_offered` is AUTOPILOT_VERSION's capability bit (None: no AUTOPILOT_VERSION came,
    so the autopilot family decides). `auto` takes setpoints wherever the vehicle has them.
    """
    can_setpoint = profile.has_modes and setpoints_offered is not False
    if wanted == "setpoint" and not can_setpoint:
        why = ("has no setpoint mode" if not profile.has_modes
               else "does not list SET_POSITION_TARGET_LOCAL_NED in AUTOPILOT_VERSION")
        raise ValueError(f"interface=setpoint: the {profile.name} vehicle {why}")
    if wanted == "auto":
        return "setpoint" if can_setpoint else "manual"
    return wanted


class ModeWatch:
    """The modes the ground station accepts its vehicle in, and the hand-over rule.

    Every vehicle HEARTBEAT is `observe`d. Once the ground station has put the vehicle in a
    mode (`switching` then `settled`), an armed vehicle seen in any other mode has been
    taken over (a pilot's switch, or the autopilot's own failsafe): `handed_over` latches
    and the link stops commanding. While a switch is under way, the mode it leaves and the
    one it enters are both accepted.
    """

    def __init__(self, profile: AutopilotProfile) -> None:
        self.profile = profile
        self.current: int | None = None  # the latest heartbeat's mode bits
        self.handed_over = False
        self._accepted: frozenset[int] = frozenset()

    def observe(self, custom_mode: int, armed: bool) -> bool:
        """Take one heartbeat's mode; True when it is the hand-over (once)."""
        self.current = custom_mode & self.profile.mode_mask
        if self.handed_over or not armed or not self._accepted or self.current in self._accepted:
            return False
        self.handed_over = True
        return True

    def shows(self, mode: Mode) -> bool:
        return self.current is not None and self.profile.same_mode(self.current, mode)

    def switching(self, mode: Mode) -> frozenset[int]:
        """A switch to `mode` begins; returns what was accepted before (for `restore`)."""
        before = self._accepted
        leaving = {self.current} if self.current is not None else set()
        self._accepted = before | leaving | {mode.custom_mode & self.profile.mode_mask}
        return before

    def settled(self, mode: Mode) -> None:
        self._accepted = frozenset({mode.custom_mode & self.profile.mode_mask})

    def restore(self, accepted: frozenset[int]) -> None:
        self._accepted = accepted
