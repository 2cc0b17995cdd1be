"""`python -m sim_bridge`: the simulated drone on the wire, scored on the truth.

    python -m sim_bridge [--protocol mavlink] [--autopilot ardupilot|px4|generic] \
        --scenario configs/fig14_room.toml \
        [--mavlink-gcs 127.0.0.1:14550] [--mavlink-port 14555] [--camera-port 8080] \
        [--zenoh-listen tcp/127.0.0.1:7448] [--seed N] [--realtime | --lockstep] [--duration-s S]

It prints where it listens (one `sim_bridge: ...` line each), runs until the mission ends
(landed and disarmed after a flight), `--duration-s` simulated seconds pass, or Ctrl-C /
SIGTERM, then prints the JSON score as its last line. A bad scenario or a busy port is one
line on stderr and exit status 2.

A scenario with `[[vehicles]]` puts them all in one room (`sim_bridge.fleet`), vehicle k
(file order, from 0) on the command line's ports plus k (`--mavlink-port`, the port of
`--mavlink-gcs`, `--camera-port`; 0 stays "any free") or its AR.Drone port base (default
`--ardrone-port-base` + 10 k); each prints its lines as `sim_bridge: vehicle NAME: ...`, and
the score is one object per vehicle (`sim_bridge.fleet_score/1`).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import errno
import json
import math
import signal
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2

from groundstation.cli_args import OneLineParser, port_number, zenoh_endpoint
from groundstation.errors import GroundstationError, InputError
from groundstation.scenario import Scenario, VehicleSpec, load_scenario
from sim_bridge.camera_server import MjpegServer
from sim_bridge.clock import LockstepClock, RealTimeClock
from sim_bridge.config import AUTOPILOTS, SimConfig, sim_config_from_scenario
from sim_bridge.drone import SimDrone
from sim_bridge.fleet import FLEET_SCORE_SCHEMA, Fleet
from sim_bridge.protocols import (
    DEFAULT_PROTOCOL,
    PROTOCOLS,
    Endpoint,
    VideoStream,
    protocol_module,
)
from sim_bridge.runner import Runner
from sim_bridge.truth_publisher import TruthPublisher, open_session, score_key, truth_key

EXIT_BAD_INPUT = 2
DEFAULT_CAMERA_PORT = 8080
_LISTEN_ERRNOS = (errno.EADDRINUSE, errno.EADDRNOTAVAIL, errno.EACCES)
ARDRONE_PORT_STRIDE = 10  # one AR.Drone's ports span base + 4 .. base + 6


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="python -m sim_bridge",
        description="A simulated quadrotor (eq. 1 dynamics, rendered bottom camera, range "
        "sensor, failsafes) that speaks a drone protocol on 127.0.0.1 and is scored on the "
        "ground truth.",
    )
    parser.add_argument(
        "--protocol",
        choices=sorted(PROTOCOLS),
        default=DEFAULT_PROTOCOL,
        help=f"wire protocol (default {DEFAULT_PROTOCOL})",
    )
    parser.add_argument(
        "--autopilot",
        choices=AUTOPILOTS,
        default=None,
        help="who the MAVLink vehicle is on the wire: ArduCopter, PX4 or the emulator's own "
        "generic dialect (default: [sim.mavlink] autopilot, itself ardupilot by default)",
    )
    parser.add_argument("--scenario", required=True, help="scenario TOML file (configs/*.toml)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: [sim] seed)")
    clock = parser.add_mutually_exclusive_group()
    clock.add_argument(
        "--realtime",
        dest="lockstep",
        action="store_false",
        help="follow the wall clock (the default: a ground station in another process)",
    )
    clock.add_argument(
        "--lockstep",
        dest="lockstep",
        action="store_true",
        help="free-run a virtual clock as fast as possible, one physics step at a time "
        "(needs --duration-s; for scripted runs and benchmarks)",
    )
    parser.set_defaults(lockstep=False)
    parser.add_argument(
        "--duration-s",
        type=float,
        default=None,
        metavar="S",
        help="stop after S simulated seconds (default: at the mission end or a signal)",
    )
    parser.add_argument(
        "--keep-running",
        action="store_true",
        help="do not stop at the mission end (landed and disarmed after a flight)",
    )
    parser.add_argument(
        "--camera-port",
        type=port_number,
        default=DEFAULT_CAMERA_PORT,
        metavar="PORT",
        help=f"HTTP port of the MJPEG bottom camera (default {DEFAULT_CAMERA_PORT}; 0: any free)",
    )
    parser.add_argument("--no-camera", action="store_true", help="serve no camera")
    parser.add_argument(
        "--zenoh-listen",
        type=zenoh_endpoint,
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="publish the truth on zenoh, listening here (e.g. tcp/127.0.0.1:7448); repeatable."
        " Without --zenoh-listen / --zenoh-connect no zenoh session is opened",
    )
    parser.add_argument(
        "--zenoh-connect",
        type=zenoh_endpoint,
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="publish the truth on zenoh, connecting here (e.g. the ground station's "
        "tcp/127.0.0.1:7447); repeatable",
    )
    for name in PROTOCOLS:
        module = protocol_module(name)
        module.add_arguments(parser.add_argument_group(f"{name}: {module.HELP}"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.duration_s is not None and not (
            math.isfinite(args.duration_s) and args.duration_s > 0
        ):
            raise InputError(f"--duration-s must be a positive number, got {args.duration_s}")
        if args.lockstep and args.duration_s is None:
            raise InputError("--lockstep needs --duration-s (nothing else would stop it)")
        if args.seed is not None and args.seed < 0:
            raise InputError(f"--seed must not be negative, got {args.seed}")
        scenario = load_scenario(args.scenario)
        config = sim_config_from_scenario(scenario)
        return asyncio.run(_serve(args, scenario, config))
    except GroundstationError as exc:
        print(f"sim_bridge: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


async def _listen(what: str, opener: Any) -> Any:
    """Await `opener`, turning a port that cannot be bound into a one-line InputError."""
    try:
        return await opener
    except OSError as exc:
        if exc.errno in _LISTEN_ERRNOS:
            raise InputError(f"{what}: cannot listen: {exc.strerror or exc}") from None
        raise


@dataclass
class _Vehicle:
    """One vehicle on the wire: its drone, its command line, and what serves it."""

    sim: SimDrone
    args: argparse.Namespace
    endpoint: Endpoint | None = None
    camera: MjpegServer | None = None
    publisher: TruthPublisher | None = None


def _offset_port(port: int, offset: int, what: str) -> int:
    """A vehicle's port: `port` + its offset (0, any free, stays 0)."""
    if port == 0:
        return 0
    if port + offset > 65535:
        raise InputError(f"{what} {port} + {offset} for a later vehicle: beyond port 65535")
    return port + offset


def vehicle_args(args: argparse.Namespace, vehicle: VehicleSpec, k: int) -> argparse.Namespace:
    """The command line as vehicle k of a `[[vehicles]]` scenario sees it: its protocol,
    autopilot and ports."""
    host, gcs_port = args.mavlink_gcs
    base = vehicle.port_base
    if base is None:
        base = _offset_port(args.ardrone_port_base, ARDRONE_PORT_STRIDE * k,
                            "--ardrone-port-base")
    return argparse.Namespace(**{
        **vars(args),
        "protocol": vehicle.protocol or args.protocol,
        "autopilot": vehicle.autopilot or args.autopilot,
        "mavlink_port": _offset_port(args.mavlink_port, k, "--mavlink-port"),
        "mavlink_gcs": (host, _offset_port(gcs_port, k, "--mavlink-gcs")),
        "camera_port": _offset_port(args.camera_port, k, "--camera-port"),
        "ardrone_port_base": base,
    })


async def _open(vehicle: _Vehicle, runner: Runner) -> None:
    """Serve one vehicle: its camera (when its protocol serves MJPEG) and its endpoint."""
    args, sim = vehicle.args, vehicle.sim
    protocol = protocol_module(args.protocol)
    video: VideoStream | None = None
    if sim.camera is not None and protocol.MJPEG_CAMERA:
        vehicle.camera = MjpegServer(sim)
        await _listen(
            f"camera on 127.0.0.1:{args.camera_port}",
            vehicle.camera.start("127.0.0.1", args.camera_port),
        )
        runner.add(vehicle.camera)
        video = VideoStream.of_camera(
            vehicle.camera.stream_uri, sim.camera.model, sim.config.camera.frame_rate_hz
        )
    vehicle.endpoint = await _listen(
        args.protocol, protocol.open_endpoint(args, sim, runner, video)
    )
    runner.add(vehicle.endpoint)


async def _serve(args: argparse.Namespace, scenario: Scenario, config: SimConfig) -> int:
    camera = not args.no_camera
    if scenario.vehicles:
        fleet = Fleet(scenario, config, seed=args.seed, camera=camera)
        runner = Runner(fleet)
        vehicles = [
            _Vehicle(sim, vehicle_args(args, spec, k))
            for k, (sim, spec) in enumerate(zip(fleet.drones, scenario.vehicles, strict=True))
        ]
    else:
        sim = SimDrone(scenario, config, seed=args.seed, camera=camera)
        runner = Runner(sim)
        vehicles = [_Vehicle(sim, args)]
    session: Any = None
    try:
        for vehicle in vehicles:
            await _open(vehicle, runner)
        if args.zenoh_listen or args.zenoh_connect:
            session = await asyncio.to_thread(open_session, args.zenoh_listen, args.zenoh_connect)
            for vehicle in vehicles:
                vehicle.publisher = TruthPublisher(vehicle.sim, session)
                runner.add(vehicle.publisher)
        _announce(scenario, vehicles, args)
        await _run_until_stopped(args, runner)
    finally:
        scores = [_final_score(v.sim, runner, v.endpoint, v.camera) for v in vehicles]
        for vehicle, score in zip(vehicles, scores, strict=True):
            if vehicle.publisher is not None:
                vehicle.publisher.publish_score(score)
                vehicle.publisher.close()
        if session is not None:
            await asyncio.to_thread(session.close)
        for vehicle in vehicles:
            if vehicle.endpoint is not None:
                vehicle.endpoint.close()
            if vehicle.camera is not None:
                await vehicle.camera.close()
    result = _fleet_score(scenario, vehicles, scores, runner) if scenario.vehicles else scores[0]
    print(json.dumps(result), flush=True)
    return 0


def _fleet_score(
    scenario: Scenario, vehicles: list[_Vehicle], scores: list[dict[str, Any]], runner: Runner
) -> dict[str, Any]:
    """The score of a `[[vehicles]]` room: one `sim_bridge.score/1` object per vehicle."""
    return {
        "schema": FLEET_SCORE_SCHEMA,
        "scenario": scenario.name,
        "scenario_file": str(scenario.source),
        "sim_time_s": round(runner.sim.time_s, 6),
        "reached_goal": sum(bool(s["reached_goal"]) for s in scores),
        "collisions": sum(int(s["collisions"]) for s in scores),
        "vehicles": scores,
    }


async def _run_until_stopped(args: argparse.Namespace, runner: Runner) -> None:
    """Run the world on the chosen clock until `--duration-s`, the mission end (unless
    `--keep-running`) or SIGINT / SIGTERM."""
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    try:
        until = math.inf if args.duration_s is None else args.duration_s
        if args.lockstep:
            await runner.run_lockstep(
                LockstepClock(), stop, until_s=until, stop_at_mission_end=not args.keep_running
            )
        else:
            await runner.run_realtime(
                RealTimeClock(), stop, until_s=until, stop_at_mission_end=not args.keep_running
            )
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(ValueError, RuntimeError):
                loop.remove_signal_handler(sig)


def _announce(scenario: Scenario, vehicles: list[_Vehicle], args: argparse.Namespace) -> None:
    fleet = bool(scenario.vehicles)
    first = vehicles[0].sim
    lines = [f"scenario {scenario.name} ({scenario.source}), seed {first.seed}"
             + ("" if fleet else f", vehicle {first.config.vehicle}")]
    where = ", ".join(
        [*(f"listen {e}" for e in args.zenoh_listen), *(f"connect {e}" for e in args.zenoh_connect)]
    )
    for vehicle in vehicles:
        name = vehicle.sim.config.vehicle
        own = vehicle.endpoint.describe() if vehicle.endpoint is not None else []
        if vehicle.camera is not None:
            own.append(f"camera: {vehicle.camera.stream_uri}")
        if where:
            own.append(f"zenoh: {truth_key(name)} and {score_key(name)} ({where})")
        lines += [f"vehicle {name}: {line}" for line in own] if fleet else own
    lines.append("clock: " + ("lockstep" if args.lockstep else "real time"))
    for line in lines:
        print(f"sim_bridge: {line}", flush=True)


def _final_score(
    sim: SimDrone, runner: Runner, endpoint: Endpoint | None, camera: MjpegServer | None
) -> dict[str, Any]:
    score = sim.score()
    score["link"] = endpoint.counters() if endpoint is not None else {}
    if sim.camera is not None:
        score["camera"] = {
            "frames_rendered": sim.camera.captured,
            "frames_dropped": sim.camera.dropped,
            "frames_served": camera.frames_encoded if camera is not None else 0,
        }
    score["runtime"] = {
        "late_wakeups": runner.late_wakeups,
        "max_lateness_ms": round(runner.max_lateness_s * 1000, 3),
    }
    return score


if __name__ == "__main__":
    # The emulator's process renders one small frame at a time: OpenCV's worker threads save
    # it little and compete with every other process for the cores (many emulators on two).
    cv2.setNumThreads(1)
    sys.exit(main())
