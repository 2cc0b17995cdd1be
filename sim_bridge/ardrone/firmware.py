"""The AR.Drone 2.0 firmware's rules around a `SimDrone`: AT commands in, navdata out.

No sockets: the endpoint (`sim_bridge.ardrone.endpoint`) hands each AT datagram to
`receive_at` and each navdata-port datagram's sender to `receive_wake_up`, and sends what
`pump` produces through the `send_navdata(packet, address)` it was given. The codecs do every
byte: `AtParser` (`sim_bridge.ardrone.at_parser`: the firmware's sequence rules; malformed,
unknown and non-finite commands dropped and counted), and the ground station's
`encode_navdata` and navdata options (spec `ardrone-protocol.md`).

What the firmware does, as emulated here:
- REF: take-off on the rising edge of bit 9 while landed (arm, then the SimDrone's take-off),
  land when bit 9 is clear in the air; the rising edge of bit 8 toggles the emergency state
  (motors cut: a drone in the air falls). Edges, not levels, because clients re-send REF
  every 30 ms: a drone that a failsafe has landed stays down while the client keeps sending
  "fly", until the client clears the bit and sets it again.
- PCMD / PCMD_MAG: `command_from_pcmd`, then scaled by the flight limits (eq. (1) describes
  the drone at the SDK's defaults: a lower `euler_angle_max` is a proportionally smaller
  command; more than the default saturates at full command) and held, as the firmware holds
  the last progressive command, until the next one; flag 0 is hover (zero inputs). The
  magnetometer fields and combined yaw are not emulated.
- CONFIG: every one sets the command-ACK state bit, CTRL 5 clears it (`command_ack_after`).
  Applied: `general:navdata_demo` (leaves bootstrap; full mode's 200 Hz option dump is not
  emulated, FALSE only clears the demo state bit), `general:navdata_options` (bit 0 demo,
  bit 1 time), `general:com_watchdog`, `video:video_channel` (1 = the bottom camera; 0, the
  front camera, is not simulated and streams nothing), the `control:*` limits of
  `ardrone_config` (a value outside the firmware's range is refused and counted). Other keys
  and multiconfig sessions (CONFIG_IDS) are acknowledged and ignored.
- Navdata: any datagram on the navdata port subscribes its sender. Bootstrap packets
  (header and checksum) until navdata_demo is set, then demo packets at 15 Hz with the demo
  option, the time option when asked for, and the range-sweep option (an emulator extension,
  `ardrone_options`) when the SimDrone has a range sensor.
- Link watchdog: the com-watchdog state bit after 50 ms without an AT command; after
  `general:com_watchdog` (2 s) the link is lost: the COM_LOST bit, navdata stops, back to
  bootstrap, the AT sequence forgotten; a drone in the air hovers (HOVERING / lost com) and,
  `lost_com_hover_s` later, lands. The SimDrone's stick failsafe (`[sim.failsafe]`) does not
  apply to this protocol: the held PCMD is the drone's until the link is lost.
- Video (`sim_bridge.ardrone.video`): the bottom camera as H.264 in PaVE frames while
  channel 1 is selected (`video_channel`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

from groundstation.link.ardrone import at
from groundstation.link.ardrone.config import (
    VIDEO_CHANNEL_BOTTOM,
    VIDEO_CHANNEL_FRONT,
    ArdroneLimits,
    with_config,
)
from groundstation.link.ardrone.navdata import (
    DEMO_OPTIONS_MASK,
    ControlState,
    DemoData,
    DroneState,
    command_ack_after,
    encode_navdata,
)
from groundstation.link.ardrone.options import (
    TIME_OPTIONS_MASK,
    encode_range_option,
    encode_time_option,
    with_options,
)
from groundstation.types import HOVER, Command, limited_command
from sim_bridge.ardrone.at_parser import AtParser
from sim_bridge.drone import CommandVerdict, SimDrone, VehiclePhase
from sim_bridge.protocols import Address
from sim_bridge.runner import TIME_EPS_S

SDK_NAVDATA_OPTIONS = DEMO_OPTIONS_MASK | (1 << 16)  # demo | vision_detect (config_keys.h)
ALWAYS_ON = (
    DroneState.PIC_VERSION_OK
    | DroneState.ATCODEC_THREAD_ON
    | DroneState.NAVDATA_THREAD_ON
    | DroneState.VIDEO_THREAD_ON
    | DroneState.ACQUISITION_THREAD_ON
)
HOVERING_LOST_COM = 8  # minor state of HOVERING (control_states.h)
COM_WATCHDOG_RANGE_S = (1, 60)  # general:com_watchdog, whole seconds


@dataclass(frozen=True, slots=True)
class ArdroneEmulatorParams:
    """The emulated firmware's timing (what the spec leaves open is marked)."""

    navdata_rate_hz: float = 15.0  # demo mode (and bootstrap)
    com_watchdog_s: float = 0.05  # no AT command this long: the com-watchdog bit
    com_lost_s: float = 2.0  # general:com_watchdog's default: the link is lost
    lost_com_hover_s: float = 1.0  # hover this long after the link is lost, then land (open)
    max_navdata_clients: int = 4  # the oldest subscriber is dropped beyond this
    video_max_backlog_bytes: int = 256 * 1024  # a client this far behind skips frames


class _Mode(enum.Enum):
    BOOTSTRAP = "bootstrap"
    DEMO = "demo"
    FULL = "full"  # asked for with navdata_demo FALSE; served like demo, without the bit


@dataclass(slots=True)
class VehicleCounters:
    """What the emulated firmware did (the AT parser's own counters come with `at_`)."""

    navdata_wake_ups: int = 0
    navdata_sent: int = 0
    navdata_send_errors: int = 0
    takeoffs: int = 0
    takeoffs_refused: int = 0  # the SimDrone said no (battery)
    takeoff_edges_ignored: int = 0  # bit 9 rising while not landed
    landings: int = 0  # REF bit 9 cleared in the air
    emergencies: int = 0
    emergency_resets: int = 0
    ftrims: int = 0
    ftrims_ignored: int = 0  # in the air
    calibrations: int = 0
    configs_applied: int = 0
    configs_refused: int = 0  # a known key with a value outside its range
    configs_ignored: int = 0  # keys (and CONFIG_IDS) not emulated
    ctrl_unsupported: int = 0  # CTRL modes other than 5 (no config dump on TCP 5559)
    comwdg: int = 0
    com_lost: int = 0
    com_regained: int = 0
    com_lost_landings: int = 0

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


class ArdroneVehicle:
    """The AR.Drone firmware around one `SimDrone`: AT in, navdata out (no sockets)."""

    def __init__(
        self,
        sim: SimDrone,
        *,
        send_navdata: Callable[[bytes, Address], None],
        now: Callable[[], float],
        params: ArdroneEmulatorParams | None = None,
    ) -> None:
        """`now()` brings the world up to the present and returns it (the runner's `sync`)."""
        self.sim = sim
        self.params = params or ArdroneEmulatorParams()
        self._send = send_navdata
        self._now = now
        self.parser = AtParser()
        self.counters = VehicleCounters()
        self.limits = ArdroneLimits()
        self.video_channel = VIDEO_CHANNEL_FRONT
        self._mode = _Mode.BOOTSTRAP
        self._options = SDK_NAVDATA_OPTIONS
        self._ack = False
        self._com_lost_after_s = self.params.com_lost_s
        self._last_at_s: float | None = None
        self._lost_at_s: float | None = None  # None: the link is up
        self._last_ref = at.Ref()
        self._held = HOVER  # the last PCMD, unscaled
        self._emergency = False
        self._crash_seen = False
        self._subscribers: dict[Address, float] = {}
        self._sequence = 0
        self._period_s = 1.0 / self.params.navdata_rate_hz
        self._next_k = math.ceil(sim.time_s / self._period_s - 1e-9)

    # ----- input -----------------------------------------------------------------------------

    def receive_at(self, datagram: bytes) -> None:
        """One datagram on the AT port (from anyone: the firmware ignores the source)."""
        now = self._now()
        for received in self.parser.feed(datagram):
            self._last_at_s = now
            if self._lost_at_s is not None:
                self._lost_at_s = None
                self.counters.com_regained += 1
            self._apply(received.command)

    def receive_wake_up(self, addr: Address) -> None:
        """Any datagram on the navdata port: stream navdata to its sender."""
        now = self._now()
        self.counters.navdata_wake_ups += 1
        self._subscribers[addr] = now
        while len(self._subscribers) > self.params.max_navdata_clients:
            del self._subscribers[min(self._subscribers, key=self._subscribers.__getitem__)]

    def _apply(self, command: at.AtCommand) -> None:
        self._ack = command_ack_after(self._ack, command)
        match command:
            case at.Ref():
                self._on_ref(command)
            case at.Pcmd() | at.PcmdMag():
                self._held = at.command_from_pcmd(command)
                self._apply_stick()
            case at.Ftrim():
                if self.sim.airborne:
                    self.counters.ftrims_ignored += 1
                else:
                    self.counters.ftrims += 1
            case at.Calib():
                self.counters.calibrations += 1
            case at.Config():
                self._on_config(command)
            case at.ConfigIds():
                self.counters.configs_ignored += 1
            case at.Ctrl(mode=mode):
                if mode != at.ControlMode.ACK:
                    self.counters.ctrl_unsupported += 1
            case at.Comwdg():
                self.counters.comwdg += 1

    def _on_ref(self, ref: at.Ref) -> None:
        takeoff_edge = ref.takeoff and not self._last_ref.takeoff
        emergency_edge = ref.emergency and not self._last_ref.emergency
        self._last_ref = ref
        sim = self.sim
        if emergency_edge:
            self._toggle_emergency()
        if self._emergency:
            return
        if takeoff_edge:
            if sim.phase is not VehiclePhase.LANDED:
                self.counters.takeoff_edges_ignored += 1
            elif sim.arm().verdict is CommandVerdict.ACCEPTED and (
                sim.takeoff().verdict is CommandVerdict.ACCEPTED
            ):
                self.counters.takeoffs += 1
            else:
                sim.disarm()
                self.counters.takeoffs_refused += 1
        elif not ref.takeoff and sim.phase in (VehiclePhase.TAKING_OFF, VehiclePhase.FLYING):
            sim.land()
            self.counters.landings += 1

    def _toggle_emergency(self) -> None:
        if self._emergency:
            self._emergency = False
            self.counters.emergency_resets += 1
            return
        self._emergency = True
        self.counters.emergencies += 1
        if self.sim.armed:
            self.sim.disarm(force=True)  # in the air: it falls
        self._crash_seen = self.sim.crashed

    def _on_config(self, command: at.Config) -> None:
        key, value = command.key, command.value
        applied = True
        if key == "general:navdata_demo" and value in ("TRUE", "FALSE"):
            self._mode = _Mode.DEMO if value == "TRUE" else _Mode.FULL
        elif key == "general:navdata_options":
            applied = self._set_options(value)
        elif key == "general:com_watchdog":
            applied = value.isdigit() and COM_WATCHDOG_RANGE_S[0] <= int(value) <= (
                COM_WATCHDOG_RANGE_S[1])
            if applied:
                self._com_lost_after_s = float(value)
        elif key == "video:video_channel":
            applied = value in (str(VIDEO_CHANNEL_FRONT), str(VIDEO_CHANNEL_BOTTOM))
            if applied:
                self.video_channel = int(value)
        else:
            limits = with_config(self.limits, key, value)
            if limits is self.limits:
                self.counters.configs_ignored += 1
                return
            applied = limits is not None
            if limits is not None:
                self.limits = limits
                self._apply_stick()
        if applied:
            self.counters.configs_applied += 1
        else:
            self.counters.configs_refused += 1

    def _set_options(self, value: str) -> bool:
        if not value.isdigit() or int(value) > 0xFFFFFFFF:
            return False
        self._options = int(value)
        return True

    def _apply_stick(self) -> None:
        """Hand the held PCMD to the SimDrone, scaled by the limits (module note)."""
        reference, limits = ArdroneLimits(), self.limits
        tilt = limits.euler_angle_max_rad / reference.euler_angle_max_rad
        up = self._held.up * limits.control_vz_max_mmps / reference.control_vz_max_mmps
        if up > 0 and self.sim.pose.z_m >= limits.altitude_max_mm / 1000.0:
            up = 0.0
        yaw = limits.control_yaw_radps / reference.control_yaw_radps
        self.sim.set_stick(limited_command(Command(
            self._held.forward * tilt, self._held.left * tilt, up, self._held.yaw_ccw * yaw)))

    # ----- the runner's side -----------------------------------------------------------------

    def next_due_s(self) -> float:
        return self._next_k * self._period_s

    def pump(self, t_s: float) -> None:
        """Link watchdog and failsafe, then the navdata packet due at t_s."""
        self._watch_link(t_s)
        if self.next_due_s() > t_s + TIME_EPS_S:
            return
        self._next_k = max(self._next_k + 1, math.floor(t_s / self._period_s + 1e-9) + 1)
        if not self._subscribers:
            return
        packet = self.navdata_packet()
        for addr in self._subscribers:
            try:
                self._send(packet, addr)
                self.counters.navdata_sent += 1
            except OSError:
                self.counters.navdata_send_errors += 1

    def _watch_link(self, t_s: float) -> None:
        sim = self.sim
        if sim.crashed and not self._crash_seen:  # a collision with crash_on_collision
            self._crash_seen = True
            self._emergency = True
        if self._last_at_s is None:
            return
        if self._lost_at_s is None and t_s - self._last_at_s > self._com_lost_after_s:
            self._lose_link(t_s)
        if self._lost_at_s is None:
            self._apply_stick()  # the firmware holds the last PCMD: keep it fresh in the sim
        elif (
            sim.airborne
            and sim.phase is not VehiclePhase.LANDING
            and t_s - self._lost_at_s >= self.params.lost_com_hover_s
        ):
            sim.land()
            self.counters.com_lost_landings += 1

    def _lose_link(self, t_s: float) -> None:
        self._lost_at_s = t_s
        self.counters.com_lost += 1
        self._subscribers.clear()
        self._mode = _Mode.BOOTSTRAP
        self._options = SDK_NAVDATA_OPTIONS
        self._ack = False
        self._sequence = 0
        self.parser.restart()
        self._held = HOVER
        self._apply_stick()

    # ----- navdata ---------------------------------------------------------------------------

    @property
    def com_lost(self) -> bool:
        return self._lost_at_s is not None

    @property
    def emergency(self) -> bool:
        return self._emergency

    def state_bits(self) -> DroneState:
        sim, t = self.sim, self.sim.time_s
        state = ALWAYS_ON
        if sim.camera is not None:
            state |= DroneState.CAMERA_READY
        if sim.airborne:
            state |= DroneState.FLYING | DroneState.ALTITUDE_CONTROL
        if self._ack:
            state |= DroneState.COMMAND_ACK
        if self._mode is _Mode.BOOTSTRAP:  # as in the firmware's own (spec V5)
            state |= DroneState.NAVDATA_BOOTSTRAP | DroneState.NAVDATA_DEMO
        elif self._mode is _Mode.DEMO:
            state |= DroneState.NAVDATA_DEMO
        if self._lost_at_s is not None:
            state |= DroneState.COM_LOST
        failsafe = sim.config.failsafe
        if failsafe.battery_enabled and sim.battery.remaining_pct < failsafe.battery_land_pct:
            state |= DroneState.LOW_BATTERY
        if self._last_at_s is None or t - self._last_at_s > self.params.com_watchdog_s:
            state |= DroneState.COM_WATCHDOG
        if self._emergency:
            state |= DroneState.EMERGENCY
        return state

    def navdata_packet(self) -> bytes:
        """The next navdata packet, describing the SimDrone now."""
        self._sequence = self._sequence % 0xFFFFFFFF + 1
        state = self.state_bits()
        if self._mode is _Mode.BOOTSTRAP:
            return encode_navdata(state, self._sequence)
        demo = self._demo() if self._options & DEMO_OPTIONS_MASK else None
        extras: list[bytes] = []
        if self._options & TIME_OPTIONS_MASK:
            extras.append(encode_time_option(self.sim.time_s))
        scan = self.sim.scan_range()
        if scan is not None:
            extras.append(encode_range_option(
                scan.bearings_rad, scan.distances_m, sector_width_rad=scan.sector_width_rad,
                min_range_m=scan.min_range_m, max_range_m=scan.max_range_m))
        return with_options(encode_navdata(state, self._sequence, demo=demo), *extras)

    def _demo(self) -> DemoData:
        sim = self.sim
        attitude, flow = sim.measure_attitude(), sim.measure_flow()
        major, minor = self._control_state()
        return DemoData(
            control_state=major,
            control_minor=minor,
            battery_pct=round(min(100.0, max(0.0, sim.battery.remaining_pct))),
            roll_rad=attitude.roll_rad,
            pitch_rad=attitude.pitch_rad,
            yaw_rad=attitude.yaw_rad,
            altitude_m=flow.ground_distance_m,
            vx_body_mps=flow.v_forward_mps,
            vy_body_mps=flow.v_left_mps,
            vz_mps=sim.state.vz_mps,
        )

    def _control_state(self) -> tuple[ControlState, int]:
        phase = self.sim.phase
        if self._emergency or phase is VehiclePhase.LANDED:
            return ControlState.LANDED, 0
        if phase is VehiclePhase.TAKING_OFF:
            return ControlState.TRANS_TAKEOFF, 0
        if phase is VehiclePhase.LANDING:
            return ControlState.TRANS_LANDING, 0
        if self._lost_at_s is not None:
            return ControlState.HOVERING, HOVERING_LOST_COM
        return (ControlState.HOVERING if self._held == HOVER else ControlState.FLYING), 0

    def counters_dict(self) -> dict[str, int]:
        parsed = {f"at_{name}": n for name, n in asdict(self.parser.counters).items()}
        return self.counters.as_dict() | parsed
