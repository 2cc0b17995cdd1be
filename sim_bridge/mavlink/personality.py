"""Who the vehicle is on the wire: `generic` (the emulator's own dialect), `ardupilot`, `px4`.

One small protocol, `Personality`, that the MAVLink vehicle (`firmware.py`) asks about modes,
sticks, commands, setpoints and vision fixes. `GenericPersonality` is the emulator as it
always was (MAV_AUTOPILOT_GENERIC, the flight phase as custom_mode, signed MANUAL_CONTROL z).
`AutopilotPersonality` flies the `Rules` of ArduCopter or PX4: their modes (`modes.py`),
their refusals, their failsafe parameters (read live from the parameter table, so a set
parameter changes what it names), its own position estimate (`external_nav.py`, fed the
fixes its source parameters select, `vision_sources.py`) and its own
inner loops (`sim_bridge.autopilot_control`), installed as the drone's flight controller.

MANUAL_CONTROL for both: x, y, r -1000..1000 (forward, right, clockwise), z the RC
throttle 0..1000 with 500 = hold the height; ArduCopter drops a packet with z < 0, PX4
clamps it. In the manual modes the sticks reach the plant (its vertical input is a climb
rate, so mid throttle holds the height as ALT_HOLD would); in LOITER / POSHOLD / POSCTL
they are velocity demands (`STICK_SPEED_MPS` full scale) and the vehicle holds where it is
when they are centred; elsewhere they are ignored.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import AXIS_FULL_SCALE
from groundstation.types import Command
from sim_bridge.autopilot_control import InnerLoop, NavState, Target
from sim_bridge.drone import CommandVerdict, SimDrone, VehiclePhase
from sim_bridge.mavlink.external_nav import STALE_AFTER_S, VehicleEstimate
from sim_bridge.mavlink.modes import ARDUCOPTER_MODES, PX4_MODES, Kind, Mode
from sim_bridge.mavlink.parameters import ParameterTable
from sim_bridge.mavlink.setpoints import SetpointStream, target_of, velocity_only
from sim_bridge.mavlink.vision_sources import fuses_vision, source_failures

STICK_SPEED_MPS = 1.0  # full horizontal stick in a position mode (indoor: not LOIT_SPEED)
STICK_DEADBAND = 0.05  # of full scale: centred
THROTTLE_DEADBAND = 0.1  # of half range around mid throttle
YAW_STICK_RADPS = 1.5  # full yaw stick
BRAKE_DONE_MPS = 0.05  # braking ends, and the hold position is taken, below this speed
UINT16_MAX = 65535
# ODOMETRY frames read as the local NED of the fixes: LOCAL_NED, the old MOCAP / VISION /
# ESTIM_NED (14, 16, 18) and LOCAL_FRD (aligned with the room when the start heading is 0).
ODOMETRY_FRAMES = (mavlink.MAV_FRAME_LOCAL_NED, 14, 16, 18, mavlink.MAV_FRAME_LOCAL_FRD)
PREARM_REPORT_S = 30.0  # while disarmed, failing pre-arm checks are reported this often

Say = Callable[[int, str], None]
"""Emit a STATUSTEXT: (MAV_SEVERITY_*, text)."""

# CUSTOM_MODE of the generic personality: the flight phase.
PHASE_CUSTOM_MODE = {
    VehiclePhase.LANDED: 0,
    VehiclePhase.TAKING_OFF: 1,
    VehiclePhase.FLYING: 2,
    VehiclePhase.LANDING: 3,
}
ARMED_FLAG: int = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
CRITICAL: int = mavlink.MAV_STATE_CRITICAL
ACTIVE: int = mavlink.MAV_STATE_ACTIVE
STANDBY: int = mavlink.MAV_STATE_STANDBY
ACCEPTED: int = mavlink.MAV_RESULT_ACCEPTED
DENIED: int = mavlink.MAV_RESULT_DENIED
VERDICT_RESULT: dict[CommandVerdict, int] = {
    CommandVerdict.ACCEPTED: mavlink.MAV_RESULT_ACCEPTED,
    CommandVerdict.TEMPORARILY_REJECTED: mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
    CommandVerdict.DENIED: mavlink.MAV_RESULT_DENIED,
}


class Personality(Protocol):
    """What the MAVLink vehicle asks its autopilot."""

    name: str
    autopilot_id: int
    estimate: VehicleEstimate
    home_ned_m: tuple[float, float, float] | None

    @property
    def mode(self) -> Mode | None: ...  # None: no modes (generic)

    def custom_mode(self) -> int: ...

    def base_mode(self) -> int: ...

    def system_status(self) -> int: ...

    def gated(self, kind: str) -> bool:
        """Whether message `kind` is taken only from the ground-station system id."""
        ...

    def gcs_heartbeat(self, t_s: float) -> None: ...

    def manual_control(self, x: int | None, y: int | None, z: int | None, r: int | None,
                       t_s: float) -> None:
        """Axes as on the wire (None: unused, INT16_MAX)."""
        ...

    def command(self, command: int, params: list[float], t_s: float) -> int | None:
        """The MAV_RESULT of a command this personality handles itself, else None."""
        ...

    def set_mode(self, base_mode: int, custom_mode: int, t_s: float) -> int | None: ...

    def setpoint(self, message: Any, t_s: float) -> None: ...

    def vision(self, message: Any, t_s: float) -> None: ...

    def odometry(self, message: Any, t_s: float) -> None: ...

    def rc_override(self, channels: list[int], t_s: float) -> None:
        """RC_CHANNELS_OVERRIDE's channels 1-4 (PWM; 0 or UINT16_MAX: not overridden)."""
        ...

    def set_origin(self, latitude_e7: int, longitude_e7: int, altitude_mm: int) -> None: ...

    def prearm_failures(self) -> list[str]: ...


class GenericPersonality:
    """The emulator's own dialect: every command the vehicle's common rules, signed sticks."""

    name = "generic"
    autopilot_id = mavlink.MAV_AUTOPILOT_GENERIC
    mode = None

    def __init__(self, sim: SimDrone) -> None:
        self.sim = sim
        self.estimate = VehicleEstimate()  # no vision here: never valid
        self.home_ned_m: tuple[float, float, float] | None = None

    def custom_mode(self) -> int:
        return PHASE_CUSTOM_MODE[self.sim.phase]

    def base_mode(self) -> int:
        base: int = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                     | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                     | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        return base | (ARMED_FLAG if self.sim.armed else 0)

    def system_status(self) -> int:
        sim = self.sim
        if sim.airborne and sim.watchdog.gcs_lost:
            return CRITICAL
        return ACTIVE if sim.armed else STANDBY

    def gated(self, kind: str) -> bool:
        return True

    def gcs_heartbeat(self, t_s: float) -> None:
        self.sim.note_gcs_heartbeat()

    def manual_control(self, x: int | None, y: int | None, z: int | None, r: int | None,
                       t_s: float) -> None:
        fx, fy, fz, fr = (0.0 if v is None else v / AXIS_FULL_SCALE for v in (x, y, z, r))
        self.sim.set_stick(Command(forward=fx, left=-fy, up=fz, yaw_ccw=-fr))

    def command(self, command: int, params: list[float], t_s: float) -> int | None:
        return None

    def set_mode(self, base_mode: int, custom_mode: int, t_s: float) -> int | None:
        return None  # no modes: SET_MODE is not answered, DO_SET_MODE unsupported

    def setpoint(self, message: Any, t_s: float) -> None:
        pass

    def vision(self, message: Any, t_s: float) -> None:
        pass

    def odometry(self, message: Any, t_s: float) -> None:
        pass

    def rc_override(self, channels: list[int], t_s: float) -> None:
        pass

    def set_origin(self, latitude_e7: int, longitude_e7: int, altitude_mm: int) -> None:
        pass

    def prearm_failures(self) -> list[str]:
        return []


@dataclass(frozen=True, slots=True)
class Rules:
    """What differs between the two autopilots, as a ground station meets it."""

    name: str
    autopilot_id: int
    modes: tuple[Mode, ...]
    boot_mode: str
    land_mode: str
    hold_mode: str  # the brake-and-hold mode (after PX4's take-off, on offboard loss)
    takeoff_mode: str | None  # NAV_TAKEOFF switches to it (PX4), or is flown in place
    takeoff_in: frozenset[str]  # the modes NAV_TAKEOFF is accepted in, when flown in place
    takeoff_height: str | None  # parameter: the height without NAV_TAKEOFF's param7
    refused: int  # MAV_RESULT of a refused mode change, arming or take-off
    needs_origin: bool  # ArduPilot: no position estimate before the EKF origin is set
    offboard_proof: bool  # PX4: OFFBOARD only on a setpoint stream already flowing
    drops_negative_throttle: bool
    gcs_enable: str  # parameter: GCS failsafe on (non-zero)
    gcs_timeout: str  # parameter: seconds of GCS silence
    rc_loss_timeout: str | None  # parameter: seconds of stick silence in a stick mode ...
    rc_loss_action: str | None  # ... and what then (PX4's NAV_RCL_ACT)
    prearm: str  # prefix of pre-arm STATUSTEXTs
    no_position: str  # the pre-arm failure of a position mode without a position estimate


ARDUPILOT = Rules(
    name="ardupilot", autopilot_id=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, modes=ARDUCOPTER_MODES,
    boot_mode="STABILIZE", land_mode="LAND", hold_mode="BRAKE", takeoff_mode=None,
    takeoff_in=frozenset({"GUIDED", "LOITER", "POSHOLD"}), takeoff_height=None,
    refused=mavlink.MAV_RESULT_FAILED,
    needs_origin=True, offboard_proof=False, drops_negative_throttle=True,
    gcs_enable="FS_GCS_ENABLE", gcs_timeout="FS_GCS_TIMEOUT", rc_loss_timeout=None,
    rc_loss_action=None, prearm="PreArm: ", no_position="Need Position Estimate",
)
PX4 = Rules(
    name="px4", autopilot_id=mavlink.MAV_AUTOPILOT_PX4, modes=PX4_MODES,
    boot_mode="POSCTL", land_mode="AUTO.LAND", hold_mode="AUTO.LOITER",
    takeoff_mode="AUTO.TAKEOFF", takeoff_in=frozenset(), takeoff_height="MIS_TAKEOFF_ALT",
    refused=mavlink.MAV_RESULT_TEMPORARILY_REJECTED, needs_origin=False, offboard_proof=True,
    drops_negative_throttle=False, gcs_enable="NAV_DLL_ACT", gcs_timeout="COM_DL_LOSS_T",
    rc_loss_timeout="COM_RC_LOSS_T", rc_loss_action="NAV_RCL_ACT",
    prearm="Preflight Fail: ", no_position="No valid local position estimate",
)
RULES = {"ardupilot": ARDUPILOT, "px4": PX4}


class AutopilotPersonality:
    """An ArduCopter or PX4 around one SimDrone: its modes, estimate, loops and failsafes."""

    def __init__(self, sim: SimDrone, rules: Rules, parameters: ParameterTable,
                 say: Say) -> None:
        self.sim = sim
        self.rules = rules
        self.name = rules.name
        self.autopilot_id = rules.autopilot_id
        self.parameters = parameters
        self._say = say
        self._modes = {m.name: m for m in rules.modes}
        self._by_number = {m.custom_mode: m for m in rules.modes}
        self.estimate = VehicleEstimate()
        self.home_ned_m: tuple[float, float, float] | None = None
        self.refused_setpoints = 0
        self._loop = InnerLoop(sim.config.plant)
        self._intent = self._modes[rules.boot_mode]
        self._flown: Mode | None = None
        self._setpoints = SetpointStream()
        self._target: Target | None = None  # the latest setpoint; None: brake and hold
        self._hold_ne: tuple[float, float] | None = None
        self._stick = (0.0, 0.0, 0.0, 0.0)  # forward, right, climb, clockwise: -1..1
        self._stick_s = -math.inf
        self._gcs_s: float | None = None
        self._gcs_failsafe = False
        self._rc_failsafe = False
        self._position_failsafe = False
        self._prearm_reported_s = -math.inf
        self._fix_received_s = -math.inf  # the vision stream's health, fused or not
        sim.flight_controller = self

    # ----- what the wire shows ---------------------------------------------------------------

    @property
    def mode(self) -> Mode:
        """The mode flown: the one chosen, or its fallback while it lacks a position."""
        intent = self._intent
        if intent.position_fallback is not None and not self.position_ok:
            return self._modes[intent.position_fallback]
        return intent

    @property
    def position_ok(self) -> bool:
        return self.estimate.valid and (self.estimate.origin is not None
                                        or not self.rules.needs_origin)

    def custom_mode(self) -> int:
        return self.mode.custom_mode

    def base_mode(self) -> int:
        armed = ARMED_FLAG if self.sim.armed else 0
        return self.mode.base_flags | armed

    def system_status(self) -> int:
        sim = self.sim
        if sim.airborne and (self._gcs_failsafe or self._rc_failsafe or self._position_failsafe):
            return CRITICAL
        on_ground = not sim.airborne if self.rules is ARDUPILOT else not sim.armed
        return STANDBY if on_ground else ACTIVE

    def prearm_failures(self) -> list[str]:
        """Why arming in the current mode would be refused (empty: it would not)."""
        mode, failures = self.mode, []
        if mode.kind is Kind.LAND:
            failures.append(f"mode {mode.name} not armable")
        if mode.needs_position:
            failures += self._position_failures()
        if mode.kind is Kind.SETPOINT and self.rules.offboard_proof and not self._setpoints.proven(
                self.sim.time_s):
            failures.append("no offboard setpoint stream")
        low = self.sim.config.failsafe.battery_land_pct
        if self.sim.config.failsafe.battery_enabled and self.sim.battery.remaining_pct < low:
            failures.append(f"battery below {low} %")
        return failures

    def _position_failures(self) -> list[str]:
        """Why the estimator has no position for a position mode: its sources, the vision
        stream's health (ArduPilot's AP_VisualOdom, while VISO_TYPE reads the fixes: one in the
        last `STALE_AFTER_S`), the estimate."""
        failures = source_failures(self.name, self.parameters)
        if (self.rules is ARDUPILOT and self.parameters.get("VISO_TYPE") > 0
                and self.sim.time_s - self._fix_received_s > STALE_AFTER_S):
            failures.append("VisOdom: not healthy")
        if not self.estimate.valid:
            failures.append(self.rules.no_position)
        elif self.rules.needs_origin and self.estimate.origin is None:
            failures.append("EKF origin not set")
        return failures

    def gated(self, kind: str) -> bool:
        # SYSID_MYGCS gates only the pilot's sticks and the failsafe heartbeat, as on both.
        return kind in ("MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "HEARTBEAT")

    # ----- input ------------------------------------------------------------------------------

    def gcs_heartbeat(self, t_s: float) -> None:
        self._gcs_s = t_s

    def manual_control(self, x: int | None, y: int | None, z: int | None, r: int | None,
                       t_s: float) -> None:
        if z is not None and z < 0:
            if self.rules.drops_negative_throttle:
                self.sim.rejected_sticks += 1
                return
            z = 0
        fx, fy, fr = (0.0 if v is None else v / AXIS_FULL_SCALE for v in (x, y, r))
        climb = 0.0 if z is None else (z - 500) / 500
        self._stick, self._stick_s = (fx, fy, max(-1.0, climb), fr), t_s
        if self.mode.kind is Kind.MANUAL:
            self.sim.set_stick(Command(forward=fx, left=-fy, up=max(-1.0, climb), yaw_ccw=-fr))

    def command(self, command: int, params: list[float], t_s: float) -> int | None:
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            return self._do_set_mode(params)
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and params[0] == 1.0:
            return self._arm()
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            height = params[6] if math.isfinite(params[6]) and params[6] > 0 else None
            return self._takeoff(height, t_s)
        if command == mavlink.MAV_CMD_NAV_LAND:
            self._enter(self._modes[self.rules.land_mode], "landing")
            return ACCEPTED
        return None

    def set_mode(self, base_mode: int, custom_mode: int, t_s: float) -> int:
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED  # a bare MAV_MODE: ArduPilot denies it (no mapping to its modes)
        mode = self._by_number.get(custom_mode)
        if mode is None:
            self._say(mavlink.MAV_SEVERITY_WARNING, f"Mode {custom_mode} not available")
            return self.rules.refused
        if mode is self._intent:
            return ACCEPTED
        reason = self._refusal(mode, t_s)
        if reason:
            self._say(mavlink.MAV_SEVERITY_WARNING, f"Mode {mode.name} refused: {reason}")
            return self.rules.refused
        if mode.kind is Kind.TAKEOFF:
            return self._takeoff(None, t_s)
        self._enter(mode, "")
        return ACCEPTED

    def setpoint(self, message: Any, t_s: float) -> None:
        target = target_of(message, self.estimate)
        if isinstance(target, str):
            self.refused_setpoints += 1
            return
        self._setpoints.note(t_s)
        self._target = target

    def vision(self, message: Any, t_s: float) -> None:
        self._fix(message.usec, message.x, message.y, t_s)

    def odometry(self, message: Any, t_s: float) -> None:
        """ODOMETRY of a local frame (taken as the room's NED, as the fixes are): its x, y."""
        if message.frame_id in ODOMETRY_FRAMES:
            self._fix(message.time_usec, message.x, message.y, t_s)

    def _fix(self, usec: int, north_m: float, east_m: float, t_s: float) -> None:
        self._fix_received_s = t_s
        if not fuses_vision(self.name, self.parameters):
            return  # as the real EKFs: a fix their source parameters do not select is unused
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            return
        capture_s = usec * 1e-6
        self.estimate.fuse(t_s, capture_s if 0 < capture_s <= t_s else t_s, north_m, east_m)

    def rc_override(self, channels: list[int], t_s: float) -> None:
        """ArduPilot's default RCMAP (1 roll, 2 pitch with low = forward, 3 throttle, 4 yaw;
        1000..2000 us) read as MANUAL_CONTROL; PX4 has no RC mapping before calibration."""
        if self.rules is not ARDUPILOT:
            return
        roll, pitch, throttle, yaw = (None if c in (0, UINT16_MAX) else c for c in channels[:4])
        self.manual_control(_centred(pitch, -1), _centred(roll, 1),
                            None if throttle is None else max(0, min(1000, throttle - 1000)),
                            _centred(yaw, 1), t_s)

    def set_origin(self, latitude_e7: int, longitude_e7: int, altitude_mm: int) -> None:
        if self.estimate.origin is None:  # set once per boot, as the EKF's
            self.estimate.origin = (latitude_e7, longitude_e7, altitude_mm)
            self._say(mavlink.MAV_SEVERITY_INFO, "EKF origin set")

    # ----- modes ------------------------------------------------------------------------------

    def _do_set_mode(self, params: list[float]) -> int:
        if not all(math.isfinite(p) for p in params[:3]):
            return DENIED
        base, p2, p3 = int(params[0]), int(params[1]), int(params[2])
        custom = (p2 << 16) | (p3 << 24) if self.rules is PX4 else p2
        return self.set_mode(base, custom, self.sim.time_s)

    def _refusal(self, mode: Mode, t_s: float) -> str:
        if mode.needs_position and mode.position_fallback is None and not self.position_ok:
            if not fuses_vision(self.name, self.parameters):
                return "vision not fused"
            return "no EKF origin" if self.estimate.valid else "no vision fix"
        if mode.kind is Kind.SETPOINT and self.rules.offboard_proof and not self._setpoints.proven(
                t_s):
            return "setpoints not above 2 Hz"
        return ""

    def _enter(self, mode: Mode, why: str) -> None:
        self._intent = mode
        if mode.kind is Kind.LAND and self.sim.airborne:
            self.sim.land()
        if mode.kind is Kind.SETPOINT and not self.rules.offboard_proof:
            self._target = None  # GUIDED starts by holding where it is
        self._say(mavlink.MAV_SEVERITY_INFO, f"Mode {mode.name}" + (f": {why}" if why else ""))

    def _arm(self) -> int:
        if self.sim.armed:
            return ACCEPTED
        if self._report_prearm(self.sim.time_s):
            return self.rules.refused
        outcome = self.sim.arm()
        if outcome.verdict is not CommandVerdict.ACCEPTED:
            return self.rules.refused
        if self.position_ok:
            self.home_ned_m = self.estimate.position_ned_m
        return ACCEPTED

    def _report_prearm(self, t_s: float) -> bool:
        """STATUSTEXT each failing pre-arm check; whether any failed."""
        failures = self.prearm_failures()
        for failure in failures:
            self._say(mavlink.MAV_SEVERITY_CRITICAL, self.rules.prearm + failure)
        self._prearm_reported_s = t_s
        return bool(failures)

    def _takeoff(self, height_m: float | None, t_s: float) -> int:
        rules, mode = self.rules, self.mode
        if rules.takeoff_mode is None and mode.name not in rules.takeoff_in:
            self._say(mavlink.MAV_SEVERITY_WARNING, f"Takeoff refused in {mode.name}")
            return rules.refused
        if not self.position_ok:
            self._say(mavlink.MAV_SEVERITY_WARNING, "Takeoff refused: no position estimate")
            return rules.refused
        if height_m is None and rules.takeoff_height is not None:
            height_m = self.parameters.get(rules.takeoff_height)
        outcome = self.sim.takeoff(height_m)
        if outcome.verdict is not CommandVerdict.ACCEPTED:
            self._say(mavlink.MAV_SEVERITY_WARNING, f"Takeoff refused: {outcome.reason}")
            return rules.refused
        if rules.takeoff_mode is not None:
            self._enter(self._modes[rules.takeoff_mode], outcome.reason)
        return ACCEPTED

    # ----- on board, every physics step (the drone's flight controller) ---------------------

    def step(self, t_s: float) -> Command | None:
        sim = self.sim
        flow, attitude = sim.measure_flow(), sim.measure_attitude()
        forward, right = (flow.v_forward_mps, -flow.v_left_mps) if flow.valid else (0.0, 0.0)
        height = flow.ground_distance_m if flow.valid else 0.0
        self.estimate.propagate(t_s, forward, right, -attitude.yaw_rad, height,
                                sim.state.vz_mps)
        if self.home_ned_m is None and self.position_ok:
            self.home_ned_m = self.estimate.position_ned_m
        self._watch(t_s)
        if not sim.armed and t_s - self._prearm_reported_s >= PREARM_REPORT_S:
            self._report_prearm(t_s)
        mode = self.mode
        if mode is not self._flown:
            self._loop.reset()
            self._hold_ne, self._flown = None, mode
        if sim.phase is not VehiclePhase.FLYING or mode.kind in (Kind.MANUAL, Kind.LAND,
                                                                  Kind.TAKEOFF):
            return None
        north, east, down = self.estimate.position_ned_m
        nav = NavState(north, east, down, self.estimate.yaw_ned_rad, forward, right)
        return self._loop.step(self._target_now(mode, t_s), nav, sim.dt_s)

    def _target_now(self, mode: Mode, t_s: float) -> Target:
        if mode.kind is Kind.SETPOINT and self._target is not None:
            self._hold_ne = None  # a hold after this target starts where that one ends
            return self._target
        if mode.kind is Kind.POSITION and t_s - self._stick_s <= (
                self.sim.config.failsafe.stick_timeout_s):
            fx, fy, climb, fr = self._stick
            climb = 0.0 if abs(climb) < THROTTLE_DEADBAND else climb
            rate = fr * YAW_STICK_RADPS if abs(fr) > STICK_DEADBAND else 0.0
            if max(abs(fx), abs(fy)) > STICK_DEADBAND:
                self._hold_ne = None
                c, s = math.cos(self.estimate.yaw_ned_rad), math.sin(self.estimate.yaw_ned_rad)
                vn = STICK_SPEED_MPS * (c * fx - s * fy)
                ve = STICK_SPEED_MPS * (s * fx + c * fy)
                return Target(velocity_ne_mps=(vn, ve), climb_down_mps=-climb,
                              yaw_rate_radps=rate)
            hold = self._brake_and_hold()
            return Target(hold.north_east_m, climb_down_mps=-climb, yaw_rate_radps=rate)
        return self._brake_and_hold()

    def _brake_and_hold(self) -> Target:
        """Zero velocity until nearly stopped, then hold that position."""
        if self._hold_ne is None:
            vn, ve, _ = self.estimate.velocity_ned_mps
            if math.hypot(vn, ve) > BRAKE_DONE_MPS:
                return Target()
            north, east, _ = self.estimate.position_ned_m
            self._hold_ne = (north, east)
        return Target(north_east_m=self._hold_ne)

    def _watch(self, t_s: float) -> None:
        """The failsafes and the mode changes the flight itself makes."""
        sim, rules, mode = self.sim, self.rules, self._intent
        if not sim.airborne:
            self._position_failsafe = False
        if sim.phase is VehiclePhase.LANDING and mode.kind is not Kind.LAND:
            self._enter(self._modes[rules.land_mode], "the vehicle is landing")
        elif sim.phase is VehiclePhase.FLYING and mode.kind is Kind.TAKEOFF:
            self._enter(self._modes[rules.hold_mode], "take-off complete")
        elif (sim.airborne and mode.needs_position and mode.position_fallback is None
              and not self.position_ok):
            self._position_failsafe = True
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "EKF failsafe: position estimate lost")
            self._enter(self._modes[rules.land_mode], "no position estimate")
        elif mode.kind is Kind.SETPOINT and self._setpoints.age_s(t_s) > self._setpoint_timeout_s():
            if rules.offboard_proof:
                self._say(mavlink.MAV_SEVERITY_WARNING, "Offboard setpoints lost")
                self._enter(self._modes[rules.hold_mode], "setpoints stopped")
            elif self._target is not None and velocity_only(self._target):
                self._target = None  # GUIDED: an old velocity target stops the vehicle
        self._watch_gcs(t_s)
        self._watch_sticks(t_s)

    def _setpoint_timeout_s(self) -> float:
        name = "COM_OF_LOSS_T" if self.rules.offboard_proof else "GUID_TIMEOUT"
        return self.parameters.get(name)

    def _watch_gcs(self, t_s: float) -> None:
        if self._gcs_s is None:
            return  # as on both: the timer runs once a ground station has been heard
        lost = t_s - self._gcs_s > self.parameters.get(self.rules.gcs_timeout)
        if not lost:
            self._gcs_failsafe = False
        elif not self._gcs_failsafe and self.parameters.get(self.rules.gcs_enable) != 0:
            self._gcs_failsafe = True
            if self.sim.airborne:
                self._say(mavlink.MAV_SEVERITY_CRITICAL, "GCS failsafe: no heartbeat")
                self.sim.failsafes["gcs_lost"] += 1
                if self._intent.kind is not Kind.LAND:
                    self._enter(self._modes[self.rules.land_mode], "GCS failsafe")


    def _watch_sticks(self, t_s: float) -> None:
        """PX4's RC loss, for the sticks of MANUAL_CONTROL: only in the modes flown by them,
        once they had been flowing. NAV_RCL_ACT 0: nothing; 1: Hold (land without a
        position); any other (Return, Land, Terminate): land, as Return cannot indoors."""
        timeout, action = self.rules.rc_loss_timeout, self.rules.rc_loss_action
        if timeout is None or action is None or self._stick_s == -math.inf:
            return
        if t_s - self._stick_s <= self.parameters.get(timeout):
            self._rc_failsafe = False
            return
        if self._rc_failsafe or not self.sim.airborne or self._intent.kind not in (
                Kind.MANUAL, Kind.POSITION):
            return
        self._rc_failsafe = True
        act = int(self.parameters.get(action))
        if act != 0:
            self._say(mavlink.MAV_SEVERITY_CRITICAL, "Manual control lost")
            hold = act == 1 and self.position_ok
            self._enter(self._modes[self.rules.hold_mode if hold else self.rules.land_mode],
                        "manual control lost")


def _centred(pwm_us: int | None, sign: int) -> int | None:
    """A centred RC channel as a MANUAL_CONTROL axis (1500 us = 0, +-500 us = +-1000)."""
    return None if pwm_us is None else max(-1000, min(1000, sign * 2 * (pwm_us - 1500)))


def make_personality(name: str, sim: SimDrone, parameters: ParameterTable,
                     say: Say) -> Personality:
    """The personality `name` (one of AUTOPILOTS) around `sim`."""
    if name == "generic":
        return GenericPersonality(sim)
    return AutopilotPersonality(sim, RULES[name], parameters, say)
