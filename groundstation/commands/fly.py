"""`groundstation fly`: fly a scenario's mission, against the emulator or a MAVLink vehicle.

    groundstation fly [--scenario FILE] [--link URI] [--fast] [--vehicle NAME] [--json]
                      [--out DIR] [--config FILE] [--zenoh-listen ENDPOINT]
                      [--zenoh-connect ENDPOINT] [--no-zenoh] [--seed N]
                      [--view [--view-port N]] [--foxglove [HOST:PORT]]

Without `--link` (or with `--link sim://`) the emulator runs in this process: in real time
its own MAVLink endpoint and MJPEG camera serve on free 127.0.0.1 ports and the ground
station's MAVLink adapter talks to them over real UDP, so a user can watch over zenoh;
`--fast` flies it in lockstep instead, without sockets, as fast as the machine allows, the
same flight for the same seed; on a scenario with `[[vehicles]]` it flies them all, each its
own ground station, hearing the others on an in-process bus (runtime/fleet_flight.py), a
log per vehicle in `--out DIR`/<name>/ and the fleet's summary at the end. `--vehicle NAME`
flies that one of the `[[vehicles]]` (its start and goal, NAME on the bus, the others heard
as peers: one ground station per drone, each in its own process).
`--link mavlink+udp://HOST:PORT` flies a MAVLink vehicle or a separately started
`python -m sim_bridge` (listen on HOST:PORT, the default, or `?mode=connect` to send to it;
docs/link.md); `--link ardrone://HOST` an AR.Drone 2.0.

While flying, one status line on stderr (in place on a terminal, a line every few seconds
otherwise; `--view` also serves the live map in the browser and prints its address:
docs/view.md; `--foxglove` serves the flight on Foxglove's live WebSocket protocol:
docs/mcap.md); at the end the summary, or with `--json` one JSON object (docs/runtime.md).
The flight log, its `flight.mcap`, the .tlog (of the MAVLink link; with `--fast`, of the
frames the lockstep traffic stands for, on the virtual clock: docs/runtime.md) and the
Fig. 14-like plot go to `--out DIR` (default a fresh folder under `[runtime.log]
directory`). The exit status is 0 whatever the outcome (not reaching the goal is a result);
a bad file or argument, an
`--out` that cannot be written, or a drone that cannot be reached within the connect
timeout, exits 2 with one line saying why, before take-off. Logging never takes the flight
down (R15): when the flight log, the .tlog, the .mcap or the plot cannot be written during
or after the flight, the flight goes on and
lands, a warning line says what was lost and the exit status is 3 (`EXIT_LOG_INCOMPLETE`):
the flight was flown, but its record is not whole, which a script must be able to tell.

This is the one module of the ground station that imports `sim_bridge`, lazily, in
`_emulator`, and it registers `sim://` in the link registry itself; what it uses of the
emulator is typed by the `Emulator` protocol. The live line is built from each tick's
snapshot (`StatusLine.line`), the summary from the flight log.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import datetime
import json
import math
import sys
import time
from collections.abc import AsyncIterator, Iterable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol, TextIO

import groundstation
from groundstation.bus.settings import BusParams
from groundstation.cli_args import zenoh_endpoint
from groundstation.errors import ConfigError, InputError
from groundstation.flight.experiment import Experiment
from groundstation.link.mavlink.params import SCHEME as MAVLINK_SCHEME
from groundstation.link.mavlink.params import MavlinkParams
from groundstation.link.registry import LinkRegistry
from groundstation.link.waiting import EventLoopClock
from groundstation.ports import Bus, Clock, DroneLink
from groundstation.runtime.camera_feed import camera_feed
from groundstation.runtime.flight_log import FlightLogWriter, read_flight_log
from groundstation.runtime.flight_loop import FlightRuntime, TickView, tile_localizer
from groundstation.runtime.mcap_log import (
    DEFAULT_LIVE,
    FlightMcap,
    MirroredLogWriter,
    live_address,
)
from groundstation.runtime.records import TruePose, floor_snapshot, truth_records
from groundstation.runtime.setup import FlightSetup, load_setup
from groundstation.runtime.summary import format_summary, summarize
from groundstation.view import add_port_argument

DEFAULT_SCENARIO = Path("configs") / "fig14_room.toml"
SIM_URI = "sim://"
LOG_NAME, TLOG_NAME, PLOT_NAME = "flight.jsonl", "flight.tlog", "flight.png"
MCAP_NAME = "flight.mcap"
BUS_OPEN_TIMEOUT_S = 10.0
EXIT_LOG_INCOMPLETE = 3
VIEW_DRAIN_S = 1.0
AIRBORNE_M = 0.3  # a fleet's tracks are drawn above this height


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, metavar="FILE",
                        help=f"scenario file (default {DEFAULT_SCENARIO}, looked up in the "
                        "working directory, then in the checkout the package runs from)")
    parser.add_argument("--link", metavar="URI",
                        help="drone link: sim:// (the default: the in-process emulator), "
                        "mavlink+udp://HOST:PORT[?mode=connect&...] or ardrone://HOST "
                        "(docs/link.md, docs/ardrone.md)")
    parser.add_argument("--fast", action="store_true",
                        help="fly the in-process emulator in lockstep, faster than real time "
                        "(a scenario with [[vehicles]]: all of them, each its own ground "
                        "station, on one in-process bus)")
    parser.add_argument("--vehicle", metavar="NAME",
                        help="fly vehicle NAME of the scenario's [[vehicles]]: its start and "
                        "goal, publishing as NAME and hearing the others as peers")
    parser.add_argument("--json", action="store_true",
                        help="print the summary as one JSON object")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="folder for the flight log, .tlog and plot (default: a fresh "
                        "folder under [runtime.log] directory, ./flights)")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="a TOML file whose tables replace the built-in defaults (the "
                        "scenario's own tables still override it)")
    parser.add_argument("--zenoh-listen", action="append", metavar="ENDPOINT",
                        type=zenoh_endpoint,
                        help="zenoh endpoint to listen on (repeatable; default "
                        "[runtime.zenoh] listen, tcp/127.0.0.1:7447)")
    parser.add_argument("--zenoh-connect", action="append", metavar="ENDPOINT",
                        type=zenoh_endpoint,
                        help="zenoh endpoint to connect to: another vehicle's ground station, "
                        "a router (repeatable; default [runtime.zenoh] connect, none)")
    parser.add_argument("--no-zenoh", action="store_true", help="publish nothing on zenoh")
    parser.add_argument("--seed", type=int, metavar="N",
                        help="the emulator's random seed (default: the scenario's [sim] seed)")
    parser.add_argument("--view", action="store_true",
                        help="serve the live map on 127.0.0.1 beside the flight (docs/view.md)")
    add_port_argument(parser, "--view-port")
    parser.add_argument("--foxglove", nargs="?", const=DEFAULT_LIVE, type=live_address,
                        metavar="HOST:PORT", help="serve Foxglove's live WebSocket protocol "
                        f"(default {DEFAULT_LIVE[0]}:{DEFAULT_LIVE[1]}; docs/mcap.md)")


def link_uri(link: str | None, *, fast: bool, seed: int | None) -> str:
    """The URI `--link` names (sim:// without it), checked against `--fast` and `--seed`."""
    if link is not None and not link.strip():
        raise InputError("--link: an empty URI (leave --link out to fly sim://)")
    uri = link or SIM_URI
    if fast and uri != SIM_URI:
        raise InputError("--fast flies the in-process emulator (sim://) only")
    if seed is not None and (seed < 0 or uri != SIM_URI):
        raise InputError("--seed takes a non-negative number and applies to sim:// only")
    return uri


def opencv_threads(*, fast: bool) -> int:
    """OpenCV's threads for a flight (`cv2.setNumThreads`). Real time: one, since frames are
    read one at a time in one worker and OpenCV's own threads would only compete with the
    tick. Lockstep: nothing runs beside an OpenCV call (the emulator's render and the tiles'
    detection wait for each other and for the tick), so every core (-1, OpenCV's default)."""
    return -1 if fast else 1


def run(args: argparse.Namespace) -> int:
    uri = link_uri(args.link, fast=args.fast, seed=args.seed)
    setup = load_setup(scenario_path(args.scenario), args.config)
    if args.vehicle is not None:
        from groundstation.runtime.fleet_flight import vehicle_setup

        setup = vehicle_setup(setup, args.vehicle)
    import cv2  # here, not at the top: `fly --help` stays light

    cv2.setNumThreads(opencv_threads(fast=args.fast))
    if args.view and args.no_zenoh:
        raise InputError("--view draws what the zenoh bus carries: drop --no-zenoh")
    bus = None if args.no_zenoh else _bus_params(setup, args.zenoh_listen, args.zenoh_connect)
    out = args.out if args.out is not None else fresh_folder(setup)
    if args.fast and args.vehicle is None and setup.scenario.vehicles:
        return _fly_fleet(setup, out, seed=args.seed, as_json=args.json)
    summary, lost = asyncio.run(fly_and_record(setup, uri, out, bus=bus, fast=args.fast,
                                          seed=args.seed, status=StatusLine(sys.stderr),
                                          view_port=args.view_port if args.view else None,
                                          foxglove=args.foxglove))
    print(json.dumps(summary) if args.json else format_summary(summary), flush=True)
    if lost:
        print(f"groundstation fly: warning: the flight's record is incomplete: "
              f"{'; '.join(lost)}", file=sys.stderr)
        return EXIT_LOG_INCOMPLETE
    return 0


def _fly_fleet(setup: FlightSetup, out: Path, *, seed: int | None, as_json: bool) -> int:
    """Every vehicle of the scenario in lockstep, in this process (runtime/fleet_flight.py):
    a flight log per vehicle in `out`/<name>/, the fleet's truth in `out`/fleet.json."""
    from groundstation.runtime.fleet_flight import fleet_summary, fly_fleet, format_fleet_summary
    from sim_bridge.config import sim_config_from_scenario
    from sim_bridge.fleet_lockstep import LockstepFleet

    async def fly() -> tuple[dict[str, Any], LockstepFleet]:
        async with LockstepFleet(setup.scenario, sim_config_from_scenario(setup.scenario),
                                 seed=seed) as fleet:
            flights = await fly_fleet(setup, fleet, out=out)
        return fleet_summary(flights, fleet.score()), fleet

    summary, fleet = asyncio.run(fly())
    (out / "fleet.json").write_text(json.dumps(summary, indent=2) + "\n")
    from groundstation.plots.fleet import save_fleet_png  # matplotlib: when drawn

    tracks = {name: [(p.t_s, p.x_m, p.y_m) for p in drone.trajectory() if p.z_m > AIRBORNE_M]
              for name, drone in zip(fleet.links, fleet.fleet.drones, strict=True)}
    save_fleet_png(out / "fleet.png", setup.scenario, tracks,
                   title=f"{setup.scenario.name}: {summary['reached']}/{len(tracks)} reached, "
                   f"{summary['collisions']} collisions")
    print(json.dumps(summary) if as_json else format_fleet_summary(summary), flush=True)
    return 0


def scenario_path(given: Path | None) -> Path:
    if given is not None:
        return given
    checkout = Path(groundstation.__file__).resolve().parent.parent
    for candidate in (Path.cwd() / DEFAULT_SCENARIO, checkout / DEFAULT_SCENARIO):
        if candidate.is_file():
            return candidate
    raise InputError(f"no default scenario {DEFAULT_SCENARIO} in {Path.cwd()} or {checkout}; "
                     "give --scenario FILE")


def _bus_params(setup: FlightSetup, listen: list[str] | None,
                connect: list[str] | None) -> BusParams:
    params = setup.runtime.zenoh
    try:
        if listen:
            params = replace(params, listen=tuple(listen))
        if connect:
            params = replace(params, connect=tuple(connect))
    except ValueError as exc:  # FieldError: a malformed endpoint
        raise InputError(f"--zenoh-listen / --zenoh-connect: {exc}") from None
    return params


def fresh_folder(setup: FlightSetup) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(setup.runtime.log.directory) / f"{stamp}-{setup.scenario.name}"
    folder, n = base, 1
    while folder.exists():
        n += 1
        folder = base.with_name(f"{base.name}-{n}")
    return folder


class SimulatedDrone(Protocol):
    """What `fly` reads of the emulator's simulated drone: the seed, the truth, the score."""

    @property
    def seed(self) -> int: ...
    @property
    def time_s(self) -> float: ...
    def trajectory(self) -> Iterable[TruePose]: ...
    def score(self) -> Mapping[str, Any]: ...


class Emulator(Protocol):
    """The in-process emulator (sim_bridge's `LockstepEmulator` or `RealtimeEmulator`)."""

    @property
    def sim(self) -> SimulatedDrone: ...
    def runtime_time_s(self, sim_time_s: float) -> float: ...


@dataclass
class _Emulated:
    """The in-process emulator: its link and clock, and how to read its truth."""

    emulator: Emulator
    link: DroneLink
    clock: Clock


@contextlib.asynccontextmanager
async def _emulator(setup: FlightSetup, *, fast: bool, seed: int | None,
                    mavlink: MavlinkParams, tlog: Path | None) -> AsyncIterator[_Emulated]:
    """Assemble `sim://`: the emulator in this process (imported only here)."""
    from groundstation.link.loopback import LoopbackParams
    from sim_bridge.config import sim_config_from_scenario
    from sim_bridge.inprocess_link import LockstepEmulator, RealtimeEmulator

    config = sim_config_from_scenario(setup.scenario)
    if fast:
        lockstep = LockstepEmulator(setup.scenario, config, seed=seed, tlog_path=tlog,
                                    link_params=LoopbackParams(
                                        connect_timeout_s=setup.runtime.connect_timeout_s,
                                        link_loss_s=setup.runtime.link_loss_s))
        async with lockstep:
            yield _Emulated(lockstep, lockstep.link, lockstep.clock)
        return
    realtime = RealtimeEmulator(setup.scenario, config, seed=seed)
    async with realtime:
        yield _Emulated(realtime, _mavlink_link(realtime.uri, mavlink, setup, tlog),
                        EventLoopClock())


def _mavlink_link(uri: str, mavlink: MavlinkParams, setup: FlightSetup,
                  tlog: Path | None) -> DroneLink:
    from groundstation.link.mavlink.adapter import MavlinkUdpLink  # pymavlink: when used

    return MavlinkUdpLink.from_uri(uri, mavlink, plant=setup.plant, tlog_path=tlog)


async def fly_and_record(setup: FlightSetup, uri: str, out: Path, *, bus: BusParams | None,
                          fast: bool, seed: int | None, status: StatusLine | None,
                          view_port: int | None = None, foxglove: tuple[str, int] | None = None,
                          experiment: Experiment | None = None
                          ) -> tuple[dict[str, Any], list[str]]:
    """Fly, write the log, the truth (emulator) and the plot; return the summary and what
    of the flight's record was lost (nothing, normally). With `experiment`, that is flown
    in place of the mission's path (`groundstation experiment`)."""
    runtime = setup.runtime
    log_path, plot_path = out / LOG_NAME, out / PLOT_NAME
    writer = _open_log(out, log_path, foxglove)
    # Every link but the AR.Drone's speaks MAVLink, or stands for it (lockstep: the
    # emulator's end records the frames it would exchange, on the virtual clock).
    scheme = uri.split("://", 1)[0]
    tlog = out / TLOG_NAME if runtime.log.tlog and scheme != "ardrone" else None
    mavlink = MavlinkParams(connect_timeout_s=runtime.connect_timeout_s,
                            link_loss_s=runtime.link_loss_s,
                            takeoff_altitude_m=setup.scenario.mission.altitude_m)
    try:
        async with contextlib.AsyncExitStack() as stack:
            zenoh_bus: Bus | None = None
            if bus is not None:
                from groundstation.bus.zenoh_bus import ZenohBus  # zenoh: when the bus opens

                try:
                    async with asyncio.timeout(BUS_OPEN_TIMEOUT_S):
                        zenoh_bus = await stack.enter_async_context(ZenohBus(bus))
                except TimeoutError:
                    raise ConfigError(f"zenoh: no session within {BUS_OPEN_TIMEOUT_S:g} s "
                                      f"(listen {', '.join(bus.listen)})") from None
                if view_port is not None:
                    await _start_view(stack, setup, bus, view_port)
            registry = LinkRegistry()
            registry.register(MAVLINK_SCHEME,
                              lambda u: _mavlink_link(u, mavlink, setup, tlog))
            registry.register("ardrone",
                              lambda u: _ardrone(u, runtime.connect_timeout_s, writer.mcap))
            emulated: _Emulated | None = None
            clock: Clock = EventLoopClock()
            if uri.split("://", 1)[0] == "sim":
                if uri != SIM_URI:
                    raise InputError(f"{uri!r}: sim:// takes no host or options "
                                     "(see --fast and --seed)")
                emulated = await stack.enter_async_context(
                    _emulator(setup, fast=fast, seed=seed, mavlink=mavlink, tlog=tlog))
                emulated_link = emulated.link
                registry.register("sim", lambda _uri: emulated_link)
                clock = emulated.clock
            flight = FlightRuntime(
                setup.scenario, link=registry.create(uri), clock=clock,
                localize=tile_localizer(setup.localizer()), params=runtime,
                control=setup.control, plant=setup.plant, planner=setup.planner, bus=zenoh_bus,
                log_writer=writer, inline_localization=True if fast else None,
                header={"link": uri, "mode": "lockstep" if fast else "realtime",
                        "seed": None if emulated is None else emulated.emulator.sim.seed,
                        "tlog": None if tlog is None else str(tlog),
                        "floor": floor_snapshot(setup.localization.pattern)},
                on_tick=status.show if status is not None else None, experiment=experiment,
                camera=camera_feed(setup.localization, runtime.zenoh.camera_rate_hz,
                                   record=writer.mcap.add_camera))
            try:
                core = await flight.run()
                if view_port is not None:  # the page gets the last state before the bus closes
                    await asyncio.sleep(VIEW_DRAIN_S)
            finally:
                if status is not None:
                    status.close()
            if emulated is not None:
                _write_truth(writer, emulated.emulator, core.summary().start_s)
    except BaseException:
        writer.close()
        if writer.records == 0:  # never connected: leave no empty files behind
            for path in (log_path, tlog, out / MCAP_NAME):
                if path is not None:
                    path.unlink(missing_ok=True)
            with contextlib.suppress(OSError):
                out.rmdir()
        raise
    writer.flush(time.monotonic())
    if writer.failure is not None:
        writer.write_kept()
    records = [*_records_on_disk(writer, log_path), *writer.unwritten()]
    lost = _lost_records(writer, records)
    from groundstation.plots.flight import save_flight_png  # matplotlib: when drawn

    try:
        save_flight_png(plot_path, records)
    except InputError as exc:  # the flight is over and flown: say so, do not fail it
        lost.append(f"no plot ({exc})")
    summary = summarize(records, log=str(log_path), plot=None if lost else str(plot_path))
    t_s = records[-1]["t_s"] if records else 0.0
    writer.append({"kind": "summary", "t_s": t_s, **summary}, time.monotonic())
    if tlog is not None:
        writer.mcap.add_tlog(tlog)
    writer.close()
    if writer.mcap.failure is not None:
        lost.append(f"flight.mcap: {writer.mcap.failure}")
    if writer.unwritten():
        lost.append(f"{len(writer.unwritten())} records kept in memory could not be written")
    return summary, lost


async def _start_view(stack: contextlib.AsyncExitStack, setup: FlightSetup, bus: BusParams,
                      port: int) -> None:
    """The live page beside the flight, on a client session of its own to the bus."""
    from groundstation.bus import credential
    from groundstation.view.bus_source import BusSource  # aiohttp and the bus: when asked for
    from groundstation.view.server import ViewServer, room_payload

    key = credential.load_or_create_key(credential.key_path(bus.operator_key_file))
    source = BusSource(connect=bus.listen, operator_key=key,
                       zenoh_config_file=bus.zenoh_config_file)
    view = await stack.enter_async_context(ViewServer(
        room_payload(setup.scenario, setup.localization.pattern), source, port=port))
    print(f"view: {view.url}", file=sys.stderr, flush=True)


def _open_log(out: Path, log_path: Path,
              foxglove: tuple[str, int] | None) -> MirroredLogWriter:
    """The flight log's writer (with flight.mcap and the Foxglove server), or an
    `InputError` naming `--out` before anything flies."""
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"--out {out}: exists and is not a folder") from None
    except OSError as exc:
        raise InputError(f"--out {out}: cannot make the folder: {exc.strerror or exc}") from None
    try:
        writer = MirroredLogWriter(log_path, out / MCAP_NAME, live=foxglove)
    except InputError as exc:
        if str(exc).startswith("--foxglove"):
            raise
        raise InputError(f"--out: {exc}") from None
    if writer.mcap.live_url is not None:
        print(f"foxglove: {writer.mcap.live_url}", file=sys.stderr, flush=True)
    return writer


def _records_on_disk(writer: FlightLogWriter, log_path: Path) -> list[dict[str, Any]]:
    """The log's records as the disk has them; none when a failed log is gone altogether."""
    try:
        return list(read_flight_log(log_path))
    except InputError:
        if writer.failure is None:
            raise
        return []


def _lost_records(writer: FlightLogWriter, records: list[dict[str, Any]]) -> list[str]:
    """What the flight log and the .tlog failed to keep, one phrase each."""
    lost = []
    if writer.failure is not None:
        lost.append(f"flight log: {writer.failure}, {writer.records_lost} records lost")
    end: Mapping[str, Any] = next((r for r in reversed(records) if r["kind"] == "end"), {})
    frames = end.get("link_counters", {}).get("tlog_frames_lost", 0)
    if frames:
        lost.append(f".tlog: {frames} frames lost")
    return lost


def _ardrone(uri: str, connect_timeout_s: float, mcap: FlightMcap) -> DroneLink:
    """An AR.Drone 2.0 link (imported when asked for: its video decoder is heavy), its raw
    traffic recorded in flight.mcap."""
    from groundstation.link.ardrone.adapter import ArdroneUdpLink
    from groundstation.link.ardrone.params import ArdroneParams

    return ArdroneUdpLink.from_uri(uri, ArdroneParams(connect_timeout_s=connect_timeout_s),
                                   traffic=mcap.record_link)


def _write_truth(writer: FlightLogWriter, emulator: Emulator, start_s: float) -> None:
    """The emulator's true trajectory and score, on the flight's time axis."""
    sim = emulator.sim
    now = time.monotonic()
    for record in truth_records(sim.trajectory(),
                                lambda t: emulator.runtime_time_s(t) - start_s,
                                sim.score(), sim.time_s):
        writer.append(record, now)


class StatusLine:
    """One live line: phase, position, distance to goal, path error, tick figures."""

    TTY_PERIOD_S = 0.25
    PLAIN_PERIOD_S = 5.0

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream
        self._tty = stream.isatty()
        self._next_s = 0.0
        self._phase = ""
        self._width = 0

    def show(self, view: TickView) -> None:
        now = time.monotonic()
        changed = view.phase != self._phase
        if not changed and now < self._next_s:
            return
        self._phase = view.phase
        self._next_s = now + (self.TTY_PERIOD_S if self._tty else self.PLAIN_PERIOD_S)
        line = self.line(view)
        if self._tty:
            self._stream.write("\r" + line.ljust(self._width))
            self._width = len(line)
        else:
            self._stream.write(line + "\n")
        self._stream.flush()

    @staticmethod
    def line(view: TickView) -> str:
        tick, f = view.snapshot, view.figures
        e, sample = tick.estimate, tick.telemetry
        where = "x -- y --" if e is None else f"x {e.x_m:5.2f} y {e.y_m:5.2f}"
        z = "--" if sample is None else f"{sample.altitude_m:4.2f}"
        goal = ("--" if e is None else
                f"{math.hypot(e.x_m - tick.goal[0], e.y_m - tick.goal[1]):4.2f} m")
        error = "--" if tick.path_error_m is None else f"{tick.path_error_m * 100:4.1f} cm"
        action = tick.verdict.action.name.lower()
        safety = ("" if action == "none"
                  else f" [{action}: {', '.join(tick.verdict.reasons)}]")
        return (f"t {tick.t_s:6.1f} s {tick.phase.value:<8}{safety} {where} z {z} m | "
                f"goal {goal} | path error {error} | ticks {f.count} overruns {f.overruns} "
                f"p99 {f.compute_ms_p99:.1f} ms")

    def close(self) -> None:
        if self._tty and self._width:
            self._stream.write("\n")
            self._stream.flush()

