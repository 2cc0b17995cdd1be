"""The lockstep link's traffic as a .tlog: the MAVLink frames the emulated vehicle and the
ground station would exchange over `mavlink+udp://`, stamped with the virtual clock.

In lockstep (`groundstation fly --fast`) the link is the in-process loopback pair, with no
MAVLink on the wire; so that pymavlink's and MAVProxy's tools read every flight, the
vehicle's end (`SimVehicle`) records what crosses the pair as the frames the real parts
send to each other, the emulator as its generic vehicle:
- the vehicle's: HEARTBEAT at its rate, ATTITUDE and OPTICAL_FLOW of each telemetry sample,
  OBSTACLE_DISTANCE of each range sweep, COMMAND_ACK of each answer, built by the
  emulator's encoders (`sim_bridge.mavlink.measurements`) from the very samples the ground
  station got;
- the ground station's: HEARTBEAT at the same rate once it has spoken, MANUAL_CONTROL of
  each command and COMMAND_LONG of each request (take-off: arm, then NAV_TAKEOFF; a resent
  request counts up `confirmation`), built by the ground station's own codec, as its
  MAVLink adapter sends them.
A stamp is the flight's Unix start plus the virtual seconds: monotonic, and as fast as
the flight.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.loopback import LinkRequest, RequestKind
from groundstation.link.mavlink.codec import MavlinkCodec
from groundstation.link.tlog import TlogWriter
from groundstation.types import Command
from sim_bridge.drone import CommandVerdict, SimDrone
from sim_bridge.mavlink import measurements
from sim_bridge.mavlink.firmware import FORCE_DISARM_MAGIC
from sim_bridge.mavlink.personality import VERDICT_RESULT, GenericPersonality
from sim_bridge.range_sensor import RangeScan
from sim_bridge.sensors import AttitudeMeasurement, FlowMeasurement

Params7 = tuple[float, float, float, float, float, float, float]
ARM: Params7 = (1, 0, 0, 0, 0, 0, 0)
REQUEST_COMMANDS: dict[RequestKind, tuple[tuple[int, Params7], ...]] = {
    # NAV_TAKEOFF's altitude 0: the vehicle's own take-off height, as the loopback flies it.
    "takeoff": ((mavlink.MAV_CMD_COMPONENT_ARM_DISARM, ARM),
                (mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 0))),
    "land": ((mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, 0, 0, 0, 0)),),
    "emergency": ((mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0, FORCE_DISARM_MAGIC, 0, 0, 0, 0, 0)),),
}


class _Sink:
    """A pymavlink `MAVLink` object's file: each frame it sends goes to the .tlog, stamped."""

    def __init__(self, write: Callable[[bytes], None]) -> None:
        self.write = write


class LockstepTlog:
    """The .tlog of one lockstep flight; every method records at virtual time `t_s`."""

    def __init__(self, writer: TlogWriter, sim: SimDrone) -> None:
        self.writer = writer
        self._epoch_s = time.time() - sim.time_s  # Unix time at virtual time 0
        self._t_s = sim.time_s
        config = sim.config
        self._vehicle = mavlink.MAVLink(_Sink(self._write), srcSystem=config.system_id,
                                        srcComponent=config.component_id)
        self._target = config.system_id, config.component_id
        self._gcs_address = config.mavlink.gcs_system_id, mavlink.MAV_COMP_ID_MISSIONPLANNER
        self._gcs = MavlinkCodec(sysid=self._gcs_address[0], compid=self._gcs_address[1])
        self._personality = GenericPersonality(sim)  # the HEARTBEAT's modes and status
        self._gcs_spoke = False
        self._sends: dict[int, int] = {}  # request id -> times received

    def heartbeats(self, t_s: float) -> None:
        self._at(t_s)
        self._vehicle.send(measurements.heartbeat(self._vehicle, self._personality))
        if self._gcs_spoke:
            self._write(self._gcs.heartbeat())

    def telemetry(self, t_s: float, attitude: AttitudeMeasurement, flow: FlowMeasurement
                  ) -> None:
        self._at(t_s)
        self._vehicle.send(measurements.attitude(self._vehicle, t_s, attitude))
        self._vehicle.send(measurements.optical_flow(self._vehicle, t_s, flow))

    def ranges(self, t_s: float, scan: RangeScan) -> None:
        self._at(t_s)
        self._vehicle.send(measurements.obstacle_distance(self._vehicle, t_s, scan))

    def command(self, t_s: float, command: Command) -> None:
        self._heard_gcs(t_s)
        self._write(self._gcs.manual_control(command, self._target[0]))

    def request(self, t_s: float, request: LinkRequest) -> None:
        self._heard_gcs(t_s)
        confirmation = self._sends.get(request.request_id, 0)
        self._sends[request.request_id] = confirmation + 1
        for command, params in REQUEST_COMMANDS[request.kind]:
            self._write(self._gcs.command_long(*self._target, command, params,
                                               min(confirmation, 255)))

    def answer(self, t_s: float, request: LinkRequest, verdict: CommandVerdict) -> None:
        self._at(t_s)
        gcs_system, gcs_component = self._gcs_address
        for command, _ in REQUEST_COMMANDS[request.kind]:
            self._vehicle.send(self._vehicle.command_ack_encode(
                command, VERDICT_RESULT[verdict], target_system=gcs_system,
                target_component=gcs_component))

    def close(self) -> None:
        self.writer.close()

    def _heard_gcs(self, t_s: float) -> None:
        self._at(t_s)
        self._gcs_spoke = True

    def _at(self, t_s: float) -> None:
        self._t_s = max(self._t_s, t_s)  # never back in time

    def _write(self, frame: bytes) -> None:
        self.writer.write(bytes(frame), self._epoch_s + self._t_s)
