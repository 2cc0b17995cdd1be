"""The telemetry an autopilot gives a ground station beyond the basic streams, built from the
vehicle's own state (its position estimate, its home, its pre-arm checks), never from truth.

Each builder takes the time and returns the messages of its id due now: none when the vehicle
has nothing to say (no position estimate yet, no home), one, or one per sensor instance
(DISTANCE_SENSOR: the downward and the forward range sensor). The vehicle streams them at
`DEFAULT_RATES_HZ` (per personality, like the autopilots' default stream sets; changed by
SET_MESSAGE_INTERVAL) and sends any of them on MAV_CMD_REQUEST_MESSAGE.

Frames: local NED is the frame of the vision fixes the vehicle fuses (room +x north, +y west);
attitude NED: roll and pitch as in the room, yaw clockwise from north (= -room yaw).
"""

from __future__ import annotations

import importlib.metadata
import math
import re
from collections.abc import Callable
from typing import Protocol, TypeAlias

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.drone import SimDrone
from sim_bridge.mavlink.parameters import ParameterTable
from sim_bridge.mavlink.vision_sources import fuses_vision

Message: TypeAlias = mavlink.MAVLink_message
Builder = Callable[[float], list[Message]]
NedVector = tuple[float, float, float]

EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial: small offsets from the EKF origin
DOWN_RANGE_MIN_CM, DOWN_RANGE_MAX_CM = 5, 400  # a downward lidar of the VL53L1X / TFmini class
DOWN_SENSOR_ID, FORWARD_SENSOR_ID = 0, 1
UINT8_UNKNOWN = 255  # DISTANCE_SENSOR.covariance: unknown

_ARDUPILOT_RATES_HZ: dict[int, float | None] = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 10.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: None,  # on request: ArduPilot streams ATTITUDE
    mavlink.MAVLINK_MSG_ID_ODOMETRY: None,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: None,  # on request (GET_HOME_POSITION, REQUEST_MESSAGE)
}
DEFAULT_RATES_HZ: dict[str, dict[int, float | None]] = {
    "ardupilot": _ARDUPILOT_RATES_HZ,
    "generic": dict.fromkeys(_ARDUPILOT_RATES_HZ),  # today's streams only; these on request
    "px4": {  # PX4's "normal" MAVLink mode streams the quaternion, odometry and home itself
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
        mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: 10.0,
        mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 30.0,
        mavlink.MAVLINK_MSG_ID_ODOMETRY: 10.0,
        mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    },
}

# Capability bits a message the vehicle reads earns (AUTOPILOT_VERSION.capabilities).
CAPABILITY_OF_MESSAGE = {
    "COMMAND_INT": mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
    "SET_POSITION_TARGET_LOCAL_NED": mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
    "SET_POSITION_TARGET_GLOBAL_INT":
        mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT,
    "SET_ATTITUDE_TARGET": mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
    "MISSION_ITEM_INT": mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
}
PARAM_CAPABILITY = {  # how PARAM_VALUE carries a value (sim_bridge.mavlink.param_protocol)
    "ardupilot": mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
    "generic": mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST,
    "px4": mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
}

BASE_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_OPTICAL_FLOW
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_AHRS
)


class Estimate(Protocol):
    """The vehicle's own position estimate (what it fused from the vision fixes)."""

    @property
    def valid(self) -> bool: ...
    @property
    def position_ned_m(self) -> NedVector: ...
    @property
    def velocity_ned_mps(self) -> NedVector: ...
    @property
    def yaw_ned_rad(self) -> float: ...
    @property
    def origin(self) -> tuple[int, int, int] | None: ...  # lat e7, lon e7, alt mm


class VehicleView(Protocol):
    """What the builders read of the vehicle (`sim_bridge.mavlink.firmware.MavlinkVehicle`)."""

    sim: SimDrone

    @property
    def autopilot(self) -> str: ...
    @property
    def parameters(self) -> ParameterTable: ...
    @property
    def estimate(self) -> Estimate: ...
    @property
    def home_ned_m(self) -> NedVector | None: ...
    def prearm_failures(self) -> list[str]: ...


def flight_sw_version(version: str) -> int:
    """An `X.Y.Z[suffix]` version as MAVLink's flight_sw_version: major, minor, patch bytes
    and the FIRMWARE_VERSION_TYPE, OFFICIAL for a plain release, else DEV (ArduPilot and PX4
    use the same layout)."""
    match = re.fullmatch(r"(\d+)\.(\d+)\.(\d+)(.*)", version)
    if match is None:
        return int(mavlink.FIRMWARE_VERSION_TYPE_DEV)
    major, minor, patch = (min(255, int(g)) for g in match.groups()[:3])
    kind = int(mavlink.FIRMWARE_VERSION_TYPE_DEV if match.group(4)
               else mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL)
    return major << 24 | minor << 16 | patch << 8 | kind


def quaternion_ned(roll_rad: float, pitch_rad: float, yaw_ned_rad: float) -> list[float]:
    """w, x, y, z of the body-FRD-to-NED rotation (Z-Y-X Euler angles)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_ned_rad / 2), math.sin(yaw_ned_rad / 2)
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]


def ned_to_body(q: list[float], v: NedVector) -> NedVector:
    """`v` (NED) in the body FRD frame of attitude `q` (the inverse rotation)."""
    w, x, y, z = q
    # Rows of R(q)^T applied to v, R the body-to-NED matrix.
    return (
        (1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y + w * z) * v[1] + 2 * (x * z - w * y) * v[2],
        2 * (x * y - w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z + w * x) * v[2],
        2 * (x * z + w * y) * v[0] + 2 * (y * z - w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2],
    )


def global_from_ned(origin: tuple[int, int, int], ned_m: NedVector) -> tuple[int, int, int]:
    """lat e7, lon e7, alt mm of a point `ned_m` from `origin` (flat earth: a room's size)."""
    lat0_e7, lon0_e7, alt0_mm = origin
    lat0_rad = math.radians(lat0_e7 * 1e-7)
    dlat_deg = math.degrees(ned_m[0] / EARTH_RADIUS_M)
    dlon_deg = math.degrees(ned_m[1] / (EARTH_RADIUS_M * max(1e-9, math.cos(lat0_rad))))
    return (round(lat0_e7 + dlat_deg * 1e7), round(lon0_e7 + dlon_deg * 1e7),
            round(alt0_mm - ned_m[2] * 1000))


def sensor_bits(vehicle: VehicleView) -> tuple[int, int, int]:
    """SYS_STATUS onboard_control_sensors present, enabled, health.

    VISION_POSITION is present when the parameters make the vehicle fuse vision fixes
    (`vision_sources.fuses_vision`: ArduPilot VISO_TYPE > 0 and EK3_SRC1_POSXY = 6, PX4
    EKF2_EV_CTRL bit 0) and healthy while its estimate is valid. PREARM_CHECK is healthy
    when the pre-arm checks pass (MAVSDK's `is_armable`). GEOFENCE is healthy but not
    present (no fence, so none breached), as ArduPilot reports it; without it MAVProxy
    announces a "fence breach"."""
    present = BASE_SENSORS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
    health = BASE_SENSORS | mavlink.MAV_SYS_STATUS_GEOFENCE  # no fence, so none breached
    if fuses_vision(vehicle.autopilot, vehicle.parameters):
        present |= mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
        if vehicle.estimate.valid:
            health |= mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
    if not vehicle.prearm_failures():
        health |= mavlink.MAV_SYS_STATUS_PREARM_CHECK
    return present, present, health


def ping_reply(mav: mavlink.MAVLink, request: Message) -> Message:
    """The answer to a PING request (target 0/0): its time and seq, back to its sender."""
    src = request.get_header()
    return mav.ping_encode(request.time_usec, request.seq, src.srcSystem, src.srcComponent)


class TelemetryMessages:
    """The builders for one vehicle; `builders()` maps message ids to them."""

    def __init__(self, vehicle: VehicleView, mav: mavlink.MAVLink, handled: frozenset[str]
                 ) -> None:
        """`handled`: the messages the vehicle reads (its capabilities follow from them)."""
        self._vehicle = vehicle
        self._mav = mav
        self._handled = handled

    def default_rates_hz(self) -> dict[int, float | None]:
        return dict(DEFAULT_RATES_HZ[self._vehicle.autopilot])

    def builders(self) -> dict[int, Builder]:
        return {
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            mavlink.MAVLINK_MSG_ID_ODOMETRY: self.odometry,
            mavlink.MAVLINK_MSG_ID_DISTANCE_SENSOR: self.distance_sensors,
        }

    def capabilities(self) -> int:
        bits = int(mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                   | PARAM_CAPABILITY[self._vehicle.autopilot])
        for name, bit in CAPABILITY_OF_MESSAGE.items():
            if name in self._handled:
                bits |= bit
        return bits

    def autopilot_version(self, t_s: float) -> list[Message]:
        version = flight_sw_version(importlib.metadata.version("groundstation"))
        return [self._mav.autopilot_version_encode(
            self.capabilities(), version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0,
            [0] * 18)]

    def home_position(self, t_s: float) -> list[Message]:
        home = self._vehicle.home_ned_m
        if home is None:
            return []  # no home yet: ArduPilot accepts the request and sends nothing
        origin = self._vehicle.estimate.origin
        lat, lon, alt = global_from_ned(origin, home) if origin is not None else (0, 0, 0)
        return [self._mav.home_position_encode(
            lat, lon, alt, home[0], home[1], home[2], [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            round(t_s * 1e6))]

    def local_position_ned(self, t_s: float) -> list[Message]:
        estimate = self._vehicle.estimate
        if not estimate.valid:
            return []  # no position: neither autopilot sends a stale one
        p, v = estimate.position_ned_m, estimate.velocity_ned_mps
        return [self._mav.local_position_ned_encode(
            _boot_ms(t_s), p[0], p[1], p[2], v[0], v[1], v[2])]

    def global_position_int(self, t_s: float) -> list[Message]:
        """The estimate placed on the globe from the EKF origin (none without one, as on both
        autopilots): what MAVSDK's `position()` and `velocity_ned()` read."""
        estimate = self._vehicle.estimate
        origin = estimate.origin
        if not estimate.valid or origin is None:
            return []
        p, v = estimate.position_ned_m, estimate.velocity_ned_mps
        lat, lon, alt = global_from_ned(origin, p)
        home = self._vehicle.home_ned_m
        above_home_mm = round(((home[2] if home is not None else 0.0) - p[2]) * 1000)
        heading_cdeg = round(math.degrees(estimate.yaw_ned_rad) * 100) % 36000
        return [self._mav.global_position_int_encode(
            _boot_ms(t_s), lat, lon, alt, above_home_mm,
            *(round(c * 100) for c in v), heading_cdeg)]

    def _attitude(self) -> tuple[list[float], tuple[float, float, float]]:
        """The AHRS attitude quaternion (NED) and body rates (FRD)."""
        a = self._vehicle.sim.measure_attitude()
        q = quaternion_ned(a.roll_rad, a.pitch_rad, -a.yaw_rad)
        return q, (a.roll_rate_radps, a.pitch_rate_radps, -a.yaw_rate_radps)

    def attitude_quaternion(self, t_s: float) -> list[Message]:
        q, rates = self._attitude()
        return [self._mav.attitude_quaternion_encode(_boot_ms(t_s), *q, *rates)]

    def odometry(self, t_s: float) -> list[Message]:
        estimate = self._vehicle.estimate
        if not estimate.valid:
            return []
        q, rates = self._attitude()
        p = estimate.position_ned_m
        v_body = ned_to_body(q, estimate.velocity_ned_mps)
        unknown = [math.nan] + [0.0] * 20  # covariance: first element NaN = unknown
        return [self._mav.odometry_encode(
            round(t_s * 1e6), mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
            p[0], p[1], p[2], q, *v_body, *rates, unknown, unknown, 0,
            mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT, 0)]

    def distance_sensors(self, t_s: float) -> list[Message]:
        """With a range sensor the forward one (the nearest return across its field of view;
        max + 1 cm = nothing in range), then the downward one (the height above the floor):
        last, so that a client keeping one DISTANCE_SENSOR (MAVSDK) keeps the downward."""
        sim = self._vehicle.sim
        boot_ms = _boot_ms(t_s)
        out = []
        scan = sim.scan_range()
        if scan is not None:
            min_cm, max_cm = round(scan.min_range_m * 100), round(scan.max_range_m * 100)
            seen = [d for d in scan.distances_m if d is not None]
            current = max_cm + 1 if not seen else max(min_cm, min(max_cm, round(min(seen) * 100)))
            fov_rad = scan.sector_width_rad * len(scan.bearings_rad)
            out.append(self._mav.distance_sensor_encode(
                boot_ms, min_cm, max_cm, current, mavlink.MAV_DISTANCE_SENSOR_LASER,
                FORWARD_SENSOR_ID, mavlink.MAV_SENSOR_ROTATION_NONE, UINT8_UNKNOWN,
                horizontal_fov=fov_rad))
        height_cm = round(sim.measure_flow().ground_distance_m * 100)
        out.append(self._mav.distance_sensor_encode(
            boot_ms, DOWN_RANGE_MIN_CM, DOWN_RANGE_MAX_CM,
            max(DOWN_RANGE_MIN_CM, min(DOWN_RANGE_MAX_CM + 1, height_cm)),
            mavlink.MAV_DISTANCE_SENSOR_LASER, DOWN_SENSOR_ID,
            mavlink.MAV_SENSOR_ROTATION_PITCH_270, UINT8_UNKNOWN))
        return out


def _boot_ms(t_s: float) -> int:
    return round(t_s * 1000) & 0xFFFFFFFF
