"""The drone's measurements as the MAVLink messages a vehicle streams: HEARTBEAT, ATTITUDE,
OPTICAL_FLOW and OBSTACLE_DISTANCE, each built from a measurement already taken.

Shared by the vehicle on the wire (`sim_bridge.mavlink.firmware`) and the lockstep link's
.tlog (`sim_bridge.lockstep_tlog`), which records the very samples the ground station got:
measuring again would draw new sensor noise. The conventions are the firmware's module note
(room -> NED: yaw and yaw rate change sign, flow y is body right; OBSTACLE_DISTANCE in
MAV_FRAME_BODY_FRD from the leftmost sector, distances in cm).
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.range_sensor import RangeScan
from sim_bridge.sensors import AttitudeMeasurement, FlowMeasurement

UINT16_MAX = 65535
OBSTACLE_SECTORS = 72  # OBSTACLE_DISTANCE.distances: a fixed array


class HeartbeatSource(Protocol):
    """Who the vehicle says it is (a personality, `sim_bridge.mavlink.personality`)."""

    autopilot_id: int

    def base_mode(self) -> int: ...
    def custom_mode(self) -> int: ...
    def system_status(self) -> int: ...


def heartbeat(mav: mavlink.MAVLink, who: HeartbeatSource) -> Any:
    return mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, who.autopilot_id, who.base_mode(),
                                who.custom_mode(), who.system_status())


def attitude(mav: mavlink.MAVLink, t_s: float, a: AttitudeMeasurement) -> Any:
    return mav.attitude_encode(round(t_s * 1000) & 0xFFFFFFFF, a.roll_rad, a.pitch_rad,
                               -a.yaw_rad, a.roll_rate_radps, a.pitch_rate_radps,
                               -a.yaw_rate_radps)


def optical_flow(mav: mavlink.MAVLink, t_s: float, f: FlowMeasurement) -> Any:
    return mav.optical_flow_encode(round(t_s * 1e6), 0, 0, 0, f.v_forward_mps, -f.v_left_mps,
                                   255 if f.valid else 0, f.ground_distance_m)


def obstacle_distance(mav: mavlink.MAVLink, t_s: float, scan: RangeScan) -> Any:
    min_cm = round(scan.min_range_m * 100)
    max_cm = round(scan.max_range_m * 100)
    distances = [UINT16_MAX] * OBSTACLE_SECTORS
    for i, d in enumerate(scan.distances_m):
        distances[i] = max_cm + 1 if d is None else max(min_cm, min(max_cm, round(d * 100)))
    width_deg = math.degrees(scan.sector_width_rad)
    whole = round(width_deg)  # the legacy integer increment, when the width is one
    return mav.obstacle_distance_encode(
        round(t_s * 1e6), mavlink.MAV_DISTANCE_SENSOR_LASER, distances,
        whole if abs(whole - width_deg) < 1e-9 and 1 <= whole <= 255 else 0, min_cm, max_cm,
        increment_f=width_deg, angle_offset=-math.degrees(scan.bearings_rad[0]),
        frame=mavlink.MAV_FRAME_BODY_FRD)
