"""AR.Drone 2.0 over UDP and TCP: the `DroneLink` adapter for the drone or its emulator.

The codecs do every byte (`ardrone.at`, `ardrone.navdata`, `ardrone.options`,
`ardrone.pave`, `h264`), `ardrone.session` decides (CONFIG rounds, the motion hold,
take-off), `ardrone.params` holds the settings and parses the `ardrone://HOST` URI; this
module owns the sockets and the timing:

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
- Video: `ardrone.video.PaveVideoReader` on the TCP port, reconnecting when it drops.
- Raw traffic: given `traffic` (`fly` hands flight.mcap's `FlightMcap.record_link`), every
  AT datagram sent (`"at"`), every navdata datagram from the drone (`"navdata"`, before it
  is decoded, rejected ones too) and every PaVE frame's header (`"video"`, as JSON: the
  H.264 bytes are not recorded) go to it with the wall-clock time they went out or came in,
  in nanoseconds. The recorder must not raise or block: it is called inline.
- take-off: FTRIM (on the ground), then the REF take-off level until navdata reports
  flying; land clears it until landed; emergency sets REF's emergency bit until navdata shows
  the emergency state (`reset_emergency` the same, back).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, fields
from typing import Any, Self

from groundstation.errors import CommandDeniedError, LinkError, LinkTimeoutError
from groundstation.link.ardrone.at import HOVER_PCMD, AtCommand, AtWriter, Comwdg, Ftrim, Pcmd, Ref
from groundstation.link.ardrone.config import ArdroneLimits
from groundstation.link.ardrone.navdata import (
    NAVDATA_WAKE_UP,
    ConfigHandshake,
    DroneState,
    Navdata,
    NavdataDecoder,
    flight_state,
)
from groundstation.link.ardrone.options import (
    TAG_RANGE_SWEEP,
    TAG_TIME,
    decode_range_option,
    decode_time_option,
    option_data,
)
from groundstation.link.ardrone.params import SCHEME, ArdroneParams, parse_uri
from groundstation.link.ardrone.session import (
    ConfigRounds,
    MotionHold,
    TakeoffStart,
    connect_configs,
    found_flying,
    takeoff_refusal,
    takeoff_settled,
    takeoff_start,
    telemetry_from_navdata,
)
from groundstation.link.ardrone.video import PaveVideoReader, TrafficRecorder
from groundstation.link.counters import LinkCounters, overwritten_counters
from groundstation.link.datagram import local_host_for, open_udp, resolve_ipv4
from groundstation.link.stamp_clock import StampClock
from groundstation.link.streams import MailboxStreams
from groundstation.link.tasks import LinkTasks
from groundstation.link.waiting import (
    EventLoopClock,
    connect_or_close,
    wait_for_flight_state,
    within,
)
from groundstation.mailbox import Mailbox
from groundstation.types import (
    HOVER,
    CameraFrame,
    Command,
    FlightState,
    RangeReading,
    limited_command,
)

log = logging.getLogger(__name__)

WATCH_PERIOD_S = 0.05
EXIT_HOVER_DATAGRAMS = 3


@dataclass(slots=True)
class ArdroneLinkCounters(LinkCounters):
    tx_nan_zeroed: int = 0  # non-finite commands sent as hover
    tx_clamped: int = 0  # components clamped to [-1, 1]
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
    range_option_rejected: int = 0
    time_option_rejected: int = 0


class ArdroneUdpLink(MailboxStreams):
    """`DroneLink` to an AR.Drone 2.0. Use `async with ArdroneUdpLink.from_uri(uri) as link:`."""

    def __init__(self, host: str, params: ArdroneParams | None = None, *,
                 traffic: TrafficRecorder | None = None) -> None:
        super().__init__()
        self.host = host
        self.params = params or ArdroneParams()
        p = self.params
        self._clock = EventLoopClock()
        self._counters = ArdroneLinkCounters()
        self._writer = AtWriter()
        self._decoder = NavdataDecoder()
        self._rounds = ConfigRounds(connect_configs(p), ConfigHandshake(
            ack_timeout_s=p.config_ack_timeout_s, ctrl_resend_s=p.ctrl_resend_s,
            attempts=p.config_attempts))
        self._frames: Mailbox[CameraFrame] = Mailbox.latest_value("frames")
        self._navdata: Mailbox[Navdata] = Mailbox.latest_value("navdata")
        self._stamps = StampClock(max_age_s=p.max_timestamp_age_s)
        self._video = PaveVideoReader(
            host, p.video_tcp_port, self._frames.put, self._stamps,
            connect_timeout_s=p.video_connect_timeout_s, read_timeout_s=p.video_read_timeout_s,
            reconnect_delay_s=p.video_reconnect_delay_s, traffic=traffic)
        self._traffic = traffic
        self._motion = MotionHold(p.command_timeout_s)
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
        self._tasks = LinkTasks("ardrone")

    @classmethod
    def from_uri(cls, uri: str, params: ArdroneParams | None = None, *,
                 traffic: TrafficRecorder | None = None) -> ArdroneUdpLink:
        host, merged = parse_uri(uri, params)
        return cls(host, merged, traffic=traffic)

    def describe(self) -> str:
        p = self.params
        return (f"AR.Drone at {self.host} (AT udp {p.at_udp_port}, navdata udp "
                f"{p.navdata_udp_port}, video tcp {p.video_tcp_port})")

    # ---- the DroneLink port -------------------------------------------------------------

    async def __aenter__(self) -> Self:
        await self._open()
        await connect_or_close(self._ready, self.params.connect_timeout_s,
                               close=self._close, silence_report=self._silence_report)
        if self._connect_problem is not None:
            problem = self._connect_problem
            await self._close()
            raise LinkTimeoutError(problem)
        self._tasks.spawn(self._video.run(), "video")
        return self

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
        self._motion.set(limited, self._clock.now_s())
        self._counters.commands_sent += 1
        self._send_motion()

    async def takeoff(self, *, timeout: float) -> None:
        deadline = self._deadline(timeout)
        navdata = self._require_navdata("take-off")
        refusal = takeoff_refusal(navdata.state)
        if refusal is not None:
            raise CommandDeniedError(f"take-off refused by the drone: {refusal}")
        start = takeoff_start(navdata)
        if start is TakeoffStart.FLYING:
            self._fly = True
            return
        if start is TakeoffStart.LANDING:
            raise CommandDeniedError("take-off refused: the drone is landing; wait until it "
                                     "has landed")
        if start is TakeoffStart.FROM_GROUND:
            # The drone takes off on the rising edge of REF's take-off bit: clear it first
            # (it may still be set from a flight that a failsafe ended), then trim.
            self._fly = False
            self._send_motion()
            await self._flat_trim()
        self._fly = True
        self._send_motion()
        try:
            reached = await within(self._clock, deadline,
                                   self._navdata.wait_for(takeoff_settled))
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
        refusal = takeoff_refusal(reached.state)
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
        return (self._counters.as_dict() | writer | navdata | self._video.all_counters()
                | overwritten_counters(self._telemetry, self._frames, self._ranges))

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

    def _send_motion(self) -> Pcmd:
        pcmd, went_silent = self._motion.pcmd(self._clock.now_s())
        if went_silent:
            self._counters.caller_silences += 1
            log.warning("no motion command for %.2f s: the drone is told to hover",
                        self.params.command_timeout_s)
        self._send_at([Ref(takeoff=self._fly, emergency=self._emergency_bit), pcmd])
        return pcmd

    def _send_at(self, commands: list[AtCommand]) -> None:
        if self._at is None:
            return
        for datagram in self._writer.pack(commands):
            self._at.sendto(datagram)
            if self._traffic is not None:
                self._traffic("at", datagram, time.time_ns())

    # ---- background work ----------------------------------------------------------------

    async def _keepalive(self) -> None:
        period_s = 1.0 / self.params.keepalive_rate_hz
        next_s = self._clock.now_s()
        while True:
            if self._send_motion() is HOVER_PCMD and self._motion.caller_silent:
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
        if self._traffic is not None:
            self._traffic("navdata", data, time.time_ns())
        navdata = self._decoder.decode(data)
        if navdata is None:
            return
        now = self._clock.now_s()
        if self._last_navdata_s == -math.inf:
            # Keep-alives start with the first navdata, holding what the drone is doing.
            self._fly = found_flying(navdata)
            self._tasks.spawn(self._keepalive(), "keepalive")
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
        measured_s = self._read_options(navdata, data, now)
        sample = telemetry_from_navdata(navdata, measured_s)
        if sample is not None:
            self._telemetry.put(sample)
            self._counters.telemetry_samples += 1
        self._navdata.put(navdata)

    def _configure(self, navdata: Navdata, now_s: float) -> None:
        """Drive the CONFIG rounds (`session.ConfigRounds`) with this packet."""
        step = self._rounds.poll(navdata, now_s)
        if step.started_again:
            self._counters.reconfigurations += 1
            self._limits = None
            log.warning("the drone is back in bootstrap mode: configuring it again")
        if step.commands:
            self._send_at(list(step.commands))
        handshake = self._rounds.handshake
        self._counters.configs_acknowledged = len(handshake.acknowledged)
        self._counters.configs_failed = len(handshake.failed)
        if step.failed:
            problem = (f"{self.describe()}: CONFIG not acknowledged after "
                       f"{self.params.config_attempts} tries: "
                       + ", ".join(f"{c.key}={c.value}" for c in step.failed))
            if self._ready.is_set():
                log.warning("%s", problem)
            else:
                self._connect_problem = problem
                self._ready.set()
        elif step.done:
            self._limits = self.params.limits
            log.info("%s: demo navdata, camera %d, limits %s", self.describe(),
                     self.params.video_channel, self._limits.describe())
            self._ready.set()

    def _read_options(self, navdata: Navdata, packet: bytes, now_s: float) -> float:
        """Take the packet's time and range options; when the drone measured what the
        packet carries, on our clock (its arrival, `now_s`, without a time option). A loaded
        ground station reads packets late and in bursts: a sweep placed with the pose of
        when it was read, while the drone turns, lands a static face where it was not."""
        measured_s = now_s
        if TAG_TIME in navdata.option_tags:
            data = option_data(packet, TAG_TIME)
            drone_s = None if data is None else decode_time_option(data)
            if drone_s is None:
                self._counters.time_option_rejected += 1
            else:
                self._stamps.observe(drone_s, now_s)
                local_s = self._stamps.to_local(drone_s, now_s, time.time())
                measured_s = now_s if local_s is None else local_s
        if TAG_RANGE_SWEEP in navdata.option_tags:
            data = option_data(packet, TAG_RANGE_SWEEP)
            sweep = None if data is None else decode_range_option(data, time_s=measured_s)
            if sweep is None:
                self._counters.range_option_rejected += 1
            else:
                self._counters.range_sweeps += 1
                self._ranges.put(sweep)
        return measured_s

    # ---- sockets ------------------------------------------------------------------------

    async def _open(self) -> None:
        p = self.params
        try:
            self._drone_ip, _ = await resolve_ipv4(self.host, None)
        except OSError as exc:
            raise LinkError(f"{SCHEME}: cannot resolve {self.host!r}: {exc.strerror or exc}"
                            ) from None
        local = (local_host_for(self._drone_ip), 0)
        try:
            self._at = await open_udp(self._on_at_reply, self._on_socket_error, local=local,
                                      remote=(self._drone_ip, p.at_udp_port))
            self._nav = await open_udp(self._on_navdata, self._on_socket_error, local=local,
                                       receive_buffer_bytes=p.receive_buffer_bytes)
        except OSError as exc:
            await self._close()
            raise LinkError(f"{SCHEME}: cannot open the sockets for {self.describe()}: "
                            f"{exc.strerror or exc}") from None
        self._tasks.spawn(self._watch(), "watch")

    async def _close(self) -> None:
        if self._at is not None:  # leave the drone holding its position, not the last command
            self._motion.set(HOVER, self._clock.now_s())
            for _ in range(EXIT_HOVER_DATAGRAMS):
                self._send_motion()
        await self._tasks.stop()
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
        pending = ", ".join(cfg.key for cfg in self._rounds.handshake.pending) or "none"
        mode = ("bootstrap" if latest is not None
                and latest.state & DroneState.NAVDATA_BOOTSTRAP else "demo")
        return (f"{text}: navdata heard ({c.accepted} packets, {mode} mode), CONFIGs not yet "
                f"acknowledged: {pending}")
