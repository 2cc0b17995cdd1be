"""The MAVLink vehicle on a UDP port, and the command line's `--protocol mavlink` entry.

`open_mavlink` binds one `UdpSocket` and serves a `MavlinkVehicle` (the firmware's rules,
`sim_bridge.mavlink.firmware`) there; `UdpEndpoint` is what the runner schedules, describes
and counts. With `--mavlink-signing-key PATH` the vehicle signs and verifies MAVLink 2
(`groundstation.link.mavlink.signing`), its timestamp persisted beside the key on close.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.cli_args import port_number
from groundstation.link.mavlink.signing import (
    SigningKey,
    first_timestamp,
    load_key,
    save_timestamp,
)
from sim_bridge.config import PARAM_PRESETS
from sim_bridge.drone import SimDrone
from sim_bridge.mavlink.firmware import MavlinkVehicle
from sim_bridge.mavlink.parameters import ParameterTable
from sim_bridge.protocols import Address, VideoStream, add_bind_argument, parse_address
from sim_bridge.runner import Runner
from sim_bridge.udp import UdpSocket, bind_udp


@dataclass
class UdpEndpoint:
    """A `MavlinkVehicle` on a bound UDP socket."""

    vehicle: MavlinkVehicle
    socket: UdpSocket
    signing: SigningKey | None = None

    @property
    def address(self) -> Address:
        return self.socket.address

    def next_due_s(self) -> float:
        return self.vehicle.next_due_s()

    def pump(self, t_s: float) -> None:
        self.vehicle.pump(t_s)

    def describe(self) -> list[str]:
        host, port = self.address
        gcs = self.vehicle.gcs
        to = f", telemetry to {gcs[0]}:{gcs[1]}" if gcs is not None else ""
        signed = f", signed with {self.signing.path}" if self.signing is not None else ""
        return [
            f"mavlink: udp {host}:{port}, system {self.vehicle.system_id} "
            f"component {self.vehicle.component_id}{to}{signed}, autopilot {self.vehicle.autopilot}"
        ]

    def counters(self) -> dict[str, int]:
        return {**self.vehicle.counters_dict(), "tx_send_errors": self.socket.errors}

    def close(self) -> None:
        self.socket.close()
        if self.signing is not None:
            save_timestamp(self.signing, self.vehicle.signing_timestamp)


async def open_mavlink(
    sim: SimDrone,
    *,
    bind: Address,
    gcs: Address | None,
    now: Callable[[], float],
    video: VideoStream | None = None,
    signing: SigningKey | None = None,
    autopilot: str | None = None,
    params_file: str | None = None,
    params_preset: str | None = None,
) -> UdpEndpoint:
    """Bind `bind` (port 0: any free one) and serve the vehicle there. OSError if busy.
    `autopilot`: the personality (None: `[sim.mavlink] autopilot`); `params_file`: the JSON
    file its changed parameters persist in (None: in memory only); `params_preset`: what its
    parameters boot with (None: `[sim.mavlink] params_preset`)."""
    timestamp = first_timestamp(signing, time.time()) if signing is not None else 0
    cfg = sim.config.mavlink
    parameters = ParameterTable.for_autopilot(autopilot or cfg.autopilot, params_file,
                                              params_preset or cfg.params_preset)
    socket = await bind_udp(*bind)
    vehicle = MavlinkVehicle(sim, send=socket.send, now=now, gcs=gcs, video=video,
                             signing_key=signing.secret if signing is not None else None,
                             signing_timestamp=timestamp, autopilot=autopilot,
                             parameters=parameters)
    socket.receive_with(vehicle.receive_datagram)
    return UdpEndpoint(vehicle, socket, signing)


# ----- the command line's protocol entry (see sim_bridge.protocols) ------------------------

HELP = "a MAVLink 2 vehicle over UDP (pymavlink's common dialect)"
MJPEG_CAMERA = True  # the camera is advertised by VIDEO_STREAM_INFORMATION, served over HTTP
DEFAULT_VEHICLE_PORT = 14555
DEFAULT_GCS = ("127.0.0.1", 14550)


def add_arguments(group: argparse._ArgumentGroup) -> None:
    group.add_argument(
        "--mavlink-port",
        type=port_number,
        default=DEFAULT_VEHICLE_PORT,
        metavar="PORT",
        help=f"UDP port the vehicle listens on (default {DEFAULT_VEHICLE_PORT}; 0: any free)",
    )
    add_bind_argument(group, "mavlink", "the vehicle")
    group.add_argument(
        "--mavlink-gcs",
        type=parse_address,
        default=DEFAULT_GCS,
        metavar="HOST:PORT",
        help="ground-station address telemetry is sent to (default 127.0.0.1:14550); "
        "every peer that talks to the vehicle gets it too",
    )
    group.add_argument(
        "--mavlink-signing-key",
        metavar="PATH",
        default=None,
        help="sign MAVLink 2 with the 32-byte key in PATH (owner-only permissions) and obey "
        "only frames signed with it (default: unsigned)",
    )
    group.add_argument(
        "--mavlink-params-file",
        metavar="PATH",
        default=None,
        help="keep the autopilot's changed parameters in this JSON file, read at start and "
        "written on every PARAM_SET (default: in memory, the boot values each run)",
    )
    group.add_argument(
        "--mavlink-params-preset",
        choices=PARAM_PRESETS,
        default=None,
        help="the parameters the autopilot boots with: indoor (the vision set-up and a GCS "
        "failsafe that lands) or firmware (the firmware defaults); default: "
        "[sim.mavlink] params_preset (indoor); a params file overrides either",
    )


async def open_endpoint(
    args: argparse.Namespace, sim: SimDrone, runner: Runner, video: VideoStream | None
) -> UdpEndpoint:
    signing = load_key(args.mavlink_signing_key) if args.mavlink_signing_key else None
    return await open_mavlink(
        sim,
        bind=(args.mavlink_bind, args.mavlink_port),
        gcs=args.mavlink_gcs,
        now=runner.sync,
        video=video,
        signing=signing,
        autopilot=args.autopilot,
        params_file=args.mavlink_params_file,
        params_preset=args.mavlink_params_preset,
    )
