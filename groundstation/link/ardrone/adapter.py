"""AR.Drone 2.0 over UDP and TCP: the `DroneLink` adapter for the drone or its emulator.

The codecs do every byte (`ardrone_at`, `ardrone_navdata`, `ardrone_options`,
`ardrone_pave`, `h264`); this module owns the sockets and the timing:

- URIs: `ardrone://HOST` with the drone's own ports: AT commands on UDP `port_base + 6`
  (5556), navdata on UDP `port_base + 4` (5554), video on TCP `port_base + 5` (5555);
  `port_base` defaults to 5550. `at_port`, `navdata_port`, `video_port` override one port
  each. Every `ArdroneParams` field (and every `ArdroneLimits` field, by its own name) may
  follow in the query, and `config=FILE` layers the `[ardrone]` table of a TOML file first:
  `ardrone://192.168.1.1`, `ardrone://127.0.0.1?port_base=20000&euler_angle_max_rad=0.15`.
- AT: from the first navdata packet on, a keep-alive sender at `keepalive_rate_hz` (30 Hz,
  the SDK's 30 ms) sends REF (the take-off level, starting as the drone reports itself, so a
  drone found in the air keeps flying; and the emergency bit) and the latest PCMD,
  independently of the caller's rate; when the caller has been silent for
  `command_timeout_s` it sends the hover PCMD instead, so a hung control loop leaves the
  drone holding its position, and a hung ground station (no keep-alive) lets the drone's own
  2 s rule hover and land it. `send_command` also sends at once. On the com-watchdog state
  bit the sequence restarts at 1 with a COMWDG, as the SDK does. Leaving the context sends
  the hover PCMD, so the drone never holds a motion command that nobody repeats.
- Navdata: the wake-up is sent until packets come (and again whenever they stop for
  `wake_up_period_s`); the first packet starts the CONFIG handshake for demo mode with the
  time option, the bottom camera (`video:video_channel`) and the limits, and entering the
  context returns once all are acknowledged and demo packets flow. A drone found back in
  bootstrap (it restarted, or declared the link lost) is configured again. Demo packets
  become `Telemetry`; the emulator's range-sweep option becomes `RangeReading`s.
- Video: `ardrone_video.PaveVideoReader` on the TCP port, reconnecting when it drops.
- take-off: FTRIM (on the ground), then the REF take-off level until navdata reports
  flying; land clears it until landed; emergency sets REF's emergency bit until navdata shows
  the emergency state (`reset_emergency` the same, back).
"""

from __future__ import annotations

import asyncio
import logging
import math
import socket
import typing
from collections.abc import AsyncIterator, Coroutine, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import TracebackType
from typing import Any, Literal, Self
from urllib.parse import parse_qsl, urlsplit

from groundstation.config import build, read_toml, require
from groundstation.errors import (
    CommandDeniedError,
    ConfigError,
    InputError,
    LinkError,
    LinkTimeoutError,
)
from groundstation.link.ardrone.at import (
    HOVER_PCMD,
    AtCommand,
    AtWriter,
    Comwdg,
    Config,
    Ftrim,
    Pcmd,
    Ref,
    config,
    pcmd_from_command,
)
from groundstation.link.ardrone.config import (
    AT_OFFSET,
    NAVDATA_OFFSET,
    PORT_BASE,
    VIDEO_CHANNEL_BOTTOM,
    VIDEO_CHANNEL_FRONT,
    VIDEO_OFFSET,
    ArdroneLimits,
    limit_configs,
)
from groundstation.link.ardrone.navdata import (
    DEMO_OPTIONS_MASK,
    NAVDATA_WAKE_UP,
    ConfigHandshake,
    ControlState,
    DroneState,
    Navdata,
    NavdataDecoder,
    demo_mode_configs,
    flight_state,
)
from groundstation.link.ardrone.options import (
    TAG_RANGE_SWEEP,
    TAG_TIME,
    TIME_OPTIONS_MASK,
    decode_range_option,
    decode_time_option,
    option_data,
)
from groundstation.link.ardrone.video import PaveVideoReader
from groundstation.link.latest import (
    DatagramCallbacks,
    EventLoopClock,
    Latest,
    cancel_and_wait,
    wait_for_flight_state,
    within,
)
from groundstation.link.mjpeg import StampClock
from groundstation.types import (
    HOVER,
    CameraFrame,
    Command,
    FlightState,
    RangeReading,
    Telemetry,
    limited_command,
)

log = logging.getLogger(__name__)

SCHEME = "ardrone"
CONFIG_TABLE = "ardrone"
WATCH_PERIOD_S = 0.05
EXIT_HOVER_DATAGRAMS = 3

_MOTORS_ON = (ControlState.TRANS_TAKEOFF, ControlState.FLYING, ControlState.HOVERING,
              ControlState.TRANS_GOTOFIX, ControlState.TRANS_LANDING, ControlState.TRANS_LOOPING)
_TAKEOFF_REFUSALS = (
    (DroneState.EMERGENCY, "the drone is in emergency (motors cut): reset_emergency() first"),
    (DroneState.LOW_BATTERY, "battery too low (navdata VBAT_LOW)"),
    (DroneState.MOTORS_PROBLEM, "motors problem"),
    (DroneState.CUTOUT_DETECTED, "a motor cut-out was detected"),
    (DroneState.SOFTWARE_FAULT, "software fault"),
)


@dataclass(frozen=True, slots=True)
class ArdroneParams:
    """AR.Drone link settings. A port of 0 means `port_base` plus that port's offset."""

    port_base: int = PORT_BASE
    at_port: int = 0  # 0: port_base + 6 (5556)
    navdata_port: int = 0  # 0: port_base + 4 (5554)
    video_port: int = 0  # 0: port_base + 5 (5555)
    connect_timeout_s: float = 5.0  # navdata in demo mode, every CONFIG acknowledged
    link_loss_s: float = 2.0  # no navdata this long: `connected` is False (the drone's own 2 s)
    keepalive_rate_hz: float = 30.0  # REF + PCMD (the SDK's 30 ms)
    command_timeout_s: float = 0.5  # caller silent this long: the keep-alive sends hover
    wake_up_period_s: float = 0.2  # navdata silent this long: wake the stream again
    config_ack_timeout_s: float = 0.5  # one CONFIG try (npm ar-drone's 500 ms)
    config_attempts: int = 3
    ctrl_resend_s: float = 0.05  # CTRL 5 re-sent until the ACK bit clears
    ftrim_repeats: int = 3  # FTRIM has no answer: sent this many times, one keep-alive apart
    video_channel: int = VIDEO_CHANNEL_BOTTOM
    video_connect_timeout_s: float = 2.0
    video_read_timeout_s: float = 2.0  # no video bytes this long: reconnect
    video_reconnect_delay_s: float = 0.5
    max_timestamp_age_s: float = 5.0  # an older (or future) capture stamp is not trusted
    receive_buffer_bytes: int = 1 << 20
    limits: ArdroneLimits = field(default_factory=ArdroneLimits)

    def __post_init__(self) -> None:
        require(1 <= self.port_base <= 65535 - 9, "port_base", "must be in 1..65526")
        for key in ("at_port", "navdata_port", "video_port"):
            require(0 <= getattr(self, key) <= 65535, key,
                    "must be in 0..65535 (0: from port_base)")
        for key in ("connect_timeout_s", "link_loss_s", "keepalive_rate_hz", "command_timeout_s",
                    "wake_up_period_s", "config_ack_timeout_s", "ctrl_resend_s",
                    "video_connect_timeout_s", "video_read_timeout_s", "video_reconnect_delay_s",
                    "max_timestamp_age_s"):
            value = getattr(self, key)
            require(math.isfinite(value) and value > 0, key, "must be positive")
        require(self.keepalive_rate_hz >= 1.0, "keepalive_rate_hz",
                "must be at least 1 Hz (the drone declares the link lost after 2 s)")
        require(self.config_attempts >= 1, "config_attempts", "must be at least 1")
        require(self.ftrim_repeats >= 1, "ftrim_repeats", "must be at least 1")
        require(self.video_channel in (VIDEO_CHANNEL_FRONT, VIDEO_CHANNEL_BOTTOM), "video_channel",
                "must be 0 (front) or 1 (bottom); the 2.0 has no other")
        require(self.receive_buffer_bytes > 0, "receive_buffer_bytes", "must be positive")

    @property
    def at_udp_port(self) -> int:
        return self.at_port or self.port_base + AT_OFFSET

    @property
    def navdata_udp_port(self) -> int:
        return self.navdata_port or self.port_base + NAVDATA_OFFSET

    @property
    def video_tcp_port(self) -> int:
        return self.video_port or self.port_base + VIDEO_OFFSET


def load_ardrone_params(path: str | Path, base: ArdroneParams | None = None) -> ArdroneParams:
    """The `[ardrone]` table of TOML file `path` layered on `base` (the defaults)."""
    document = read_toml(path)
    return build(ArdroneParams, document.get(CONFIG_TABLE, {}), source=str(path),
                 where=CONFIG_TABLE, base=base or ArdroneParams())


def parse_uri(uri: str, base: ArdroneParams | None = None) -> tuple[str, ArdroneParams]:
    """The host and settings of an `ardrone://HOST?key=value&...` URI (see the module note)."""
    parts = urlsplit(uri)
    if parts.scheme != SCHEME:
        raise InputError(f"{uri!r}: not an {SCHEME}:// URI")
    if not parts.hostname:
        raise InputError(f"{uri!r}: give the drone's address, e.g. {SCHEME}://192.168.1.1 "
                         "(the address the AR.Drone has on its own Wi-Fi)")
    if ":" in parts.netloc.rsplit("]", 1)[-1]:
        raise InputError(f"{uri!r}: the AR.Drone uses three ports; set them with "
                         "?port_base=N (AT N+6, navdata N+4, video N+5) or at_port=, "
                         "navdata_port=, video_port=")
    query = dict(parse_qsl(parts.query, keep_blank_values=True))
    params = base or ArdroneParams()
    config_file = query.pop("config", None)
    if config_file is not None:
        params = load_ardrone_params(config_file, params)
    params = build(ArdroneParams, _typed_query(query, uri), source=uri, where="link URI",
                   base=params)
    return parts.hostname, params


def _typed_query(query: Mapping[str, str], uri: str) -> dict[str, object]:
    """URI query strings typed after the fields they name; limits keys go to `limits`."""
    own = typing.get_type_hints(ArdroneParams)
    limit_hints = typing.get_type_hints(ArdroneLimits)
    table: dict[str, object] = {}
    limits: dict[str, object] = {}
    for key, text in query.items():
        if key in limit_hints:
            limits[key] = _typed(limit_hints[key], key, text, uri)
        elif key in own and key != "limits":
            table[key] = _typed(own[key], key, text, uri)
        else:
            known = sorted([*(k for k in own if k != "limits"), *limit_hints, "config"])
            raise ConfigError(f"{uri}: [link URI] unknown key {key!r} (known: {', '.join(known)})")
    if limits:
        table["limits"] = limits
    return table


def _typed(hint: object, key: str, text: str, uri: str) -> object:
    try:
        if hint is bool:
            if text.lower() not in ("true", "false"):
                raise ValueError
            return text.lower() == "true"
        if hint is int:
            return int(text)
        if hint is float:
            return float(text)
    except ValueError:
        kind = "true or false" if hint is bool else "a number"
        raise ConfigError(f"{uri}: [link URI] {key}: expected {kind}, got {text!r}") from None
    return text


def navdata_configs() -> list[Config]:
    """Demo mode with the demo and time options (the time maps video stamps to our clock)."""
    options = DEMO_OPTIONS_MASK | TIME_OPTIONS_MASK
    return [config(c.key, options) if c.key == "general:navdata_options" else c
            for c in demo_mode_configs()]


def connect_configs(params: ArdroneParams) -> list[Config]:
    """Every CONFIG sent at connect, in order: navdata, camera, then the limits."""
    return [*navdata_configs(), config("video:video_channel", params.video_channel),
            *limit_configs(params.limits)]


def _motors_on(navdata: Navdata) -> bool:
    if navdata.state & DroneState.EMERGENCY:
        return False
    if navdata.demo is None:
        return bool(navdata.state & DroneState.FLYING)
    return navdata.demo.control_state in _MOTORS_ON


def _takeoff_refusal(state: DroneState) -> str | None:
    return next((why for bit, why in _TAKEOFF_REFUSALS if state & bit), None)


@dataclass(slots=True)
class LinkCounters:
    commands_sent: int = 0  # send_command calls
    tx_nan_zeroed: int = 0  # non-finite commands sent as hover
    tx_clamped: int = 0  # components clamped to [-1, 1]
    tx_socket_errors: int = 0
    keepalive_datagrams: int = 0
    keepalive_hover: int = 0  # keep-alives that sent hover because the caller was silent
    caller_silences: int = 0  # times the caller went silent for command_timeout_s
    keepalive_late: int = 0  # keep-alive ticks more than a period late (the loop stalled)
    comwdg_sent: int = 0  # COMWDG + sequence restart on the com-watchdog bit
    wake_ups_sent: int = 0
    navdata_resyncs: int = 0  # navdata silences after which the sequence rule restarted
    rx_other_source: int = 0  # navdata-port datagrams not from the drone
    configs_acknowledged: int = 0
    configs_failed: int = 0
    reconfigurations: int = 0  # the drone was found back in bootstrap and configured again
    link_lost: int = 0
    link_restored: int = 0
    telemetry_samples: int = 0
    range_sweeps: int = 0
    range_option_rejected: int = 0
    time_option_rejected: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


class ArdroneUdpLink:
    """`DroneLink` to an AR.Drone 2.0. Use `async with ArdroneUdpLink.from_uri(uri) as link:`."""

    def __init__(self, host: str, params: ArdroneParams | None = None) -> None:
        self.host = host
        self.params = params or ArdroneParams()
        p = self.params
        self._clock = EventLoopClock()
        self._counters = LinkCounters()
        self._writer = AtWriter()
        self._decoder = NavdataDecoder()
        self._handshake = ConfigHandshake(ack_timeout_s=p.config_ack_timeout_s,
                                          ctrl_resend_s=p.ctrl_resend_s,
                                          attempts=p.config_attempts)
        self._configs = connect_configs(p)
        self._round: Literal["running", "done", "failed"] | None = None  # CONFIG rounds
        self._round_failed_from = 0  # where this round's failures start in handshake.failed
        self._telemetry: Latest[Telemetry] = Latest()
        self._frames: Latest[CameraFrame] = Latest()
        self._ranges: Latest[RangeReading] = Latest()
        self._navdata: Latest[Navdata] = Latest()
        self._stamps = StampClock(max_age_s=p.max_timestamp_age_s)
        self._video = PaveVideoReader(
            host, p.video_tcp_port, self._frames.put, self._stamps,
            connect_timeout_s=p.video_connect_timeout_s, read_timeout_s=p.video_read_timeout_s,
            reconnect_delay_s=p.video_reconnect_delay_s)
        self._command = HOVER
        self._command_s = -math.inf
        self._caller_silent = True
        self._fly = False  # REF take-off level
        self._emergency_bit = False  # REF emergency bit (the drone toggles on its rising edge)
        self._ready = asyncio.Event()
        self._connect_problem: str | None = None
        self._limits: ArdroneLimits | None = None
        self._drone_ip = ""
        self._last_navdata_s = -math.inf
        self._last_wake_up_s = -math.inf
        self._resynced = True  # nothing to resynchronise before the first packet
        self._connected = False
        self._at: asyncio.DatagramTransport | None = None
        self._nav: asyncio.DatagramTransport | None = None
        self._tasks: list[asyncio.Task[None]] = []

    @classmethod
    def from_uri(cls, uri: str, params: ArdroneParams | None = None) -> ArdroneUdpLink:
        host, merged = parse_uri(uri, params)
        return cls(host, merged)

    def describe(self) -> str:
        p = self.params
        return (f"AR.Drone at {self.host} (AT udp {p.at_udp_port}, navdata udp "
                f"{p.navdata_udp_port}, video tcp {p.video_tcp_port})")

    # ---- the DroneLink port -------------------------------------------------------------

    async def __aenter__(self) -> Self:
        await self._open()
        try:
            async with asyncio.timeout(self.params.connect_timeout_s):
                await self._ready.wait()
        except TimeoutError:
            report = self._silence_report()
            await self._close()
            raise LinkTimeoutError(report) from None
        except BaseException:
            await self._close()
            raise
        if self._connect_problem is not None:
            problem = self._connect_problem
            await self._close()
            raise LinkTimeoutError(problem)
        self._spawn(self._video.run(), "video")
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self._close()

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self._telemetry.stream()

    def frames(self) -> AsyncIterator[CameraFrame]:
        return self._frames.stream()

    def ranges(self) -> AsyncIterator[RangeReading]:
        """The emulator's range sweeps (its navdata extension); nothing from a real AR.Drone,
        which has no range sensor."""
        return self._ranges.stream()

    def send_command(self, cmd: Command) -> None:
        """Send `cmd` now; the keep-alive repeats it (see the module note) until the next one,
        or sends hover once the caller has been silent for `command_timeout_s`."""
        limited = limited_command(cmd)
        if not cmd.is_finite():
            self._counters.tx_nan_zeroed += 1
        elif limited != cmd:
            self._counters.tx_clamped += 1
        self._command = limited
        self._command_s = self._clock.now_s()
        self._counters.commands_sent += 1
        self._send_motion()

    async def takeoff(self, *, timeout: float) -> None:
        deadline = self._deadline(timeout)
        navdata = self._require_navdata("take-off")
        refusal = _takeoff_refusal(navdata.state)
        if refusal is not None:
            raise CommandDeniedError(f"take-off refused by the drone: {refusal}")
        state = flight_state(navdata)
        if state is FlightState.FLYING:
            self._fly = True
            return
        if state is FlightState.LANDING:
            raise CommandDeniedError("take-off refused: the drone is landing; wait until it "
                                     "has landed")
        if state is not FlightState.TAKING_OFF:
            # The drone takes off on the rising edge of REF's take-off bit: clear it first
            # (it may still be set from a flight that a failsafe ended), then trim.
            self._fly = False
            self._send_motion()
            await self._flat_trim()
        self._fly = True
        self._send_motion()
        try:
            reached = await within(self._clock, deadline, self._navdata.wait_for(
                lambda n: flight_state(n) is FlightState.FLYING
                or _takeoff_refusal(n.state) is not None))
        except TimeoutError:
            self._fly = False
            latest = self._navdata.value
            now = flight_state(latest) if latest is not None else "no navdata"
            raise LinkTimeoutError(f"take-off: the drone did not report flying within "
                                   f"{timeout:g} s (it reports: {now}); take-off level cleared"
                                   ) from None
        except EOFError:
            self._fly = False
            raise LinkError("take-off: the link closed while waiting") from None
        refusal = _takeoff_refusal(reached.state)
        if refusal is not None:
            self._fly = False
            raise CommandDeniedError(f"take-off refused by the drone: {refusal}")

    async def land(self, *, timeout: float) -> None:
        """Land where it is; returns at once when the drone is in emergency (motors cut)."""
        deadline = self._deadline(timeout)
        navdata = self._require_navdata("landing")
        self._fly = False
        self._send_motion()
        if navdata.state & DroneState.EMERGENCY:
            return
        await wait_for_flight_state(self._telemetry, FlightState.LANDED, action="landing",
                                    clock=self._clock, deadline_s=deadline)

    async def emergency(self, *, timeout: float) -> None:
        """Cut the motors (REF's emergency bit); returns once navdata shows the emergency."""
        navdata = self._navdata.value  # sent even without fresh navdata; confirmed by it
        self._fly = False
        if navdata is not None and navdata.state & DroneState.EMERGENCY:
            return  # the bit toggles: sending it again would reset the emergency
        await self._toggle_emergency(True, self._deadline(timeout), "emergency")

    async def reset_emergency(self, *, timeout: float) -> None:
        """Leave the emergency state (the drone is on the floor, motors cut) so it can take
        off again; returns at once when it is not in emergency."""
        navdata = self._require_navdata("emergency reset")
        if navdata.state & DroneState.EMERGENCY:
            await self._toggle_emergency(False, self._deadline(timeout), "emergency reset")

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def limits(self) -> ArdroneLimits | None:
        """The flight limits the drone acknowledged (None until it has)."""
        return self._limits

    @property
    def counters(self) -> Mapping[str, int]:
        writer = {f"at_{f.name}": getattr(self._writer.counters, f.name)
                  for f in fields(self._writer.counters)}
        navdata = {f"navdata_{f.name}": getattr(self._decoder.counters, f.name)
                   for f in fields(self._decoder.counters)}
        return self._counters.as_dict() | writer | navdata | self._video.all_counters() | {
            "telemetry_overwritten": self._telemetry.overwritten,
            "frames_overwritten": self._frames.overwritten,
            "ranges_overwritten": self._ranges.overwritten,
        }

    # ---- commands -----------------------------------------------------------------------

    def _deadline(self, timeout: float) -> float:
        return self._clock.now_s() + timeout

    def _require_navdata(self, action: str) -> Navdata:
        navdata = self._navdata.value
        if navdata is None or not self._connected:
            raise LinkError(f"{action}: no navdata from the drone ({self.describe()})")
        return navdata

    async def _flat_trim(self) -> None:
        period_s = 1.0 / self.params.keepalive_rate_hz
        for _ in range(self.params.ftrim_repeats):
            self._send_at([Ftrim()])
            await asyncio.sleep(period_s)

    async def _toggle_emergency(self, goal: bool, deadline: float, action: str) -> None:
        # The drone toggles on the bit's rising edge: send it clear, then set.
        self._emergency_bit = False
        self._send_motion()
        self._emergency_bit = True
        self._send_motion()
        try:
            await within(self._clock, deadline, self._navdata.wait_for(
                lambda n: bool(n.state & DroneState.EMERGENCY) is goal))
        except TimeoutError:
            raise LinkTimeoutError(f"{action}: the drone did not confirm it in time") from None
        except EOFError:
            raise LinkError(f"{action}: the link closed while waiting") from None
        finally:
            self._emergency_bit = False
            self._send_motion()

    def _pcmd(self, now_s: float) -> Pcmd:
        if now_s - self._command_s > self.params.command_timeout_s:
            if not self._caller_silent and self._command_s > -math.inf:
                self._counters.caller_silences += 1
                log.warning("no motion command for %.2f s: the drone is told to hover",
                            self.params.command_timeout_s)
            self._caller_silent = True
            return HOVER_PCMD
        self._caller_silent = False
        return pcmd_from_command(self._command)

    def _send_motion(self) -> Pcmd:
        pcmd = self._pcmd(self._clock.now_s())
        self._send_at([Ref(takeoff=self._fly, emergency=self._emergency_bit), pcmd])
        return pcmd

    def _send_at(self, commands: list[AtCommand]) -> None:
        if self._at is None:
            return
        for datagram in self._writer.pack(commands):
            self._at.sendto(datagram)

    # ---- background work ----------------------------------------------------------------

    def _spawn(self, coro: Coroutine[Any, Any, None], name: str) -> None:
        task = asyncio.get_running_loop().create_task(coro, name=f"ardrone-{name}")
        task.add_done_callback(_log_crash)
        self._tasks.append(task)

    async def _keepalive(self) -> None:
        period_s = 1.0 / self.params.keepalive_rate_hz
        next_s = self._clock.now_s()
        while True:
            if self._send_motion() is HOVER_PCMD and self._caller_silent:
                self._counters.keepalive_hover += 1
            self._counters.keepalive_datagrams += 1
            next_s += period_s
            now = self._clock.now_s()
            if now > next_s + period_s:  # a stalled loop: start again, do not burst
                self._counters.keepalive_late += 1
                next_s = now
            await self._clock.sleep_until(next_s)

    async def _watch(self) -> None:
        """Link loss, and waking the navdata stream while it is silent."""
        p = self.params
        while True:
            now = self._clock.now_s()
            silent_s = now - self._last_navdata_s
            if self._connected and silent_s > p.link_loss_s:
                self._connected = False
                self._counters.link_lost += 1
                log.warning("no navdata for %.1f s from %s: link lost", silent_s, self.describe())
            if silent_s >= p.wake_up_period_s and now - self._last_wake_up_s >= p.wake_up_period_s:
                if not self._resynced:  # a receive timeout: the sequence rule starts over
                    self._decoder.resync()
                    self._resynced = True
                    self._counters.navdata_resyncs += 1
                self._wake_up(now)
            await asyncio.sleep(WATCH_PERIOD_S)

    def _wake_up(self, now_s: float) -> None:
        if self._nav is not None:
            self._nav.sendto(NAVDATA_WAKE_UP, (self._drone_ip, self.params.navdata_udp_port))
            self._counters.wake_ups_sent += 1
            self._last_wake_up_s = now_s

    # ---- navdata ------------------------------------------------------------------------

    def _on_navdata(self, data: bytes, addr: Any) -> None:
        if (addr[0], addr[1]) != (self._drone_ip, self.params.navdata_udp_port):
            self._counters.rx_other_source += 1
            return
        navdata = self._decoder.decode(data)
        if navdata is None:
            return
        now = self._clock.now_s()
        if self._last_navdata_s == -math.inf:
            # Keep-alives start with the first navdata, holding what the drone is doing: a
            # drone found in the air (a restarted ground station) keeps flying, and hovers,
            # until the caller decides.
            self._fly = _motors_on(navdata) and flight_state(navdata) is not FlightState.LANDING
            self._spawn(self._keepalive(), "keepalive")
        self._last_navdata_s = now
        self._resynced = False
        if not self._connected:
            if self._ready.is_set():
                self._counters.link_restored += 1
                log.warning("navdata from %s again: link restored", self.describe())
            self._connected = True
        state = navdata.state
        if state & DroneState.COM_WATCHDOG and not state & DroneState.NAVDATA_BOOTSTRAP:
            self._writer.restart()  # the drone expects a restarted count (spec §1.3)
            self._send_at([Comwdg()])
            self._counters.comwdg_sent += 1
        self._configure(navdata, now)
        self._read_options(navdata, data, now)
        if navdata.demo is not None:
            d = navdata.demo
            self._telemetry.put(Telemetry(
                time_s=now, roll_rad=d.roll_rad, pitch_rad=d.pitch_rad, yaw_rad=d.yaw_rad,
                altitude_m=d.altitude_m, vx_body_mps=d.vx_body_mps, vy_body_mps=d.vy_body_mps,
                vz_mps=d.vz_mps, battery_pct=float(d.battery_pct), armed=_motors_on(navdata),
                flight_state=flight_state(navdata)))
            self._counters.telemetry_samples += 1
        self._navdata.put(navdata)

    def _configure(self, navdata: Navdata, now_s: float) -> None:
        """Run the CONFIG handshake: a round on the first packet, another whenever the drone
        is found back in bootstrap after a round has ended."""
        handshake = self._handshake
        bootstrap = bool(navdata.state & DroneState.NAVDATA_BOOTSTRAP)
        if handshake.idle and (self._round is None or (bootstrap and self._round != "running")):
            if self._round is not None:
                self._counters.reconfigurations += 1
                log.warning("the drone is back in bootstrap mode: configuring it again")
            self._round = "running"
            self._round_failed_from = len(handshake.failed)
            self._limits = None
            handshake.submit(*self._configs)
        commands = handshake.poll(navdata.state, now_s)
        if commands:
            self._send_at(commands)
        self._counters.configs_acknowledged = len(handshake.acknowledged)
        self._counters.configs_failed = len(handshake.failed)
        if self._round != "running" or not handshake.idle:
            return
        failed = handshake.failed[self._round_failed_from:]
        if failed:
            self._round = "failed"
            problem = (f"{self.describe()}: CONFIG not acknowledged after "
                       f"{self.params.config_attempts} tries: "
                       + ", ".join(f"{c.key}={c.value}" for c in failed))
            if self._ready.is_set():
                log.warning("%s", problem)
            else:
                self._connect_problem = problem
                self._ready.set()
        elif navdata.demo is not None and navdata.state & DroneState.NAVDATA_DEMO:
            self._round = "done"
            self._limits = self.params.limits
            log.info("%s: demo navdata, camera %d, limits %s", self.describe(),
                     self.params.video_channel, self._limits.describe())
            self._ready.set()

    def _read_options(self, navdata: Navdata, packet: bytes, now_s: float) -> None:
        if TAG_TIME in navdata.option_tags:
            data = option_data(packet, TAG_TIME)
            drone_s = None if data is None else decode_time_option(data)
            if drone_s is None:
                self._counters.time_option_rejected += 1
            else:
                self._stamps.observe(drone_s, now_s)
        if TAG_RANGE_SWEEP in navdata.option_tags:
            data = option_data(packet, TAG_RANGE_SWEEP)
            sweep = None if data is None else decode_range_option(data, time_s=now_s)
            if sweep is None:
                self._counters.range_option_rejected += 1
            else:
                self._counters.range_sweeps += 1
                self._ranges.put(sweep)

    # ---- sockets ------------------------------------------------------------------------

    async def _open(self) -> None:
        loop = asyncio.get_running_loop()
        p = self.params
        try:
            infos = await loop.getaddrinfo(self.host, None, family=socket.AF_INET,
                                           type=socket.SOCK_DGRAM)
        except OSError as exc:
            raise LinkError(f"{SCHEME}: cannot resolve {self.host!r}: {exc.strerror or exc}"
                            ) from None
        self._drone_ip = str(infos[0][4][0])
        local = "127.0.0.1" if self._drone_ip.startswith("127.") else "0.0.0.0"
        try:
            self._at, _ = await loop.create_datagram_endpoint(
                lambda: DatagramCallbacks(self._on_at_reply, self._on_socket_error),
                local_addr=(local, 0), remote_addr=(self._drone_ip, p.at_udp_port))
            self._nav, _ = await loop.create_datagram_endpoint(
                lambda: DatagramCallbacks(self._on_navdata, self._on_socket_error),
                local_addr=(local, 0), family=socket.AF_INET)
        except OSError as exc:
            await self._close()
            raise LinkError(f"{SCHEME}: cannot open the sockets for {self.describe()}: "
                            f"{exc.strerror or exc}") from None
        sock = self._nav.get_extra_info("socket")
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, p.receive_buffer_bytes)
        self._spawn(self._watch(), "watch")

    async def _close(self) -> None:
        if self._at is not None:  # leave the drone holding its position, not the last command
            self._command, self._command_s = HOVER, self._clock.now_s()
            for _ in range(EXIT_HOVER_DATAGRAMS):
                self._send_motion()
        await cancel_and_wait(self._tasks)
        self._tasks.clear()
        for mailbox in (self._telemetry, self._frames, self._ranges, self._navdata):
            mailbox.close()
        for transport in (self._at, self._nav):
            if transport is not None:
                transport.close()
        self._at = self._nav = None
        self._connected = False

    def _on_at_reply(self, data: bytes, addr: Any) -> None:
        self._counters.rx_other_source += 1  # the drone sends nothing to the AT socket

    def _on_socket_error(self, exc: Exception) -> None:
        self._counters.tx_socket_errors += 1
        log.debug("AR.Drone socket error: %s", exc)

    def _silence_report(self) -> str:
        p, c = self.params, self._decoder.counters
        text = f"{self.describe()}: not ready within {p.connect_timeout_s:g} s"
        if c.packets() == 0:
            hint = ("nothing on the navdata port after "
                    f"{self._counters.wake_ups_sent} wake-ups; is the drone's Wi-Fi joined, "
                    "or the emulator running (python -m sim_bridge --protocol ardrone)?")
            if self._counters.rx_other_source:
                hint += f" ({self._counters.rx_other_source} datagrams from other addresses)"
            return f"{text}: {hint}"
        if c.accepted == 0:
            rejected = {f.name: getattr(c, f.name) for f in fields(c) if getattr(c, f.name)}
            return f"{text}: {c.packets()} navdata packets, none valid: {rejected}"
        latest = self._navdata.value
        pending = ", ".join(cfg.key for cfg in self._handshake.pending) or "none"
        mode = ("bootstrap" if latest is not None
                and latest.state & DroneState.NAVDATA_BOOTSTRAP else "demo")
        return (f"{text}: navdata heard ({c.accepted} packets, {mode} mode), CONFIGs not yet "
                f"acknowledged: {pending}")


def _log_crash(task: asyncio.Task[None]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("%s stopped", task.get_name(), exc_info=task.exception())
