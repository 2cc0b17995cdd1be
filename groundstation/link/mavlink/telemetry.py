"""MAVLink messages to project values: telemetry samples, range sweeps, the frame maps.

Pure: no sockets, no clock reads (the receive time comes in as an argument). The messages
are those `mavlink.codec` accepted (whitelisted, finite, in range).

Frames. MAVLink is NED with a front-right-down body; the project's room frame is x, y on the
floor, z up, yaw counter-clockwise (docs/frames.md). The ground station takes room +x as
north, so room +y is west: (x, y, z) = (north, -east, -down) and yaw_room = -yaw_ned. Both
maps are their own inverse. Roll and pitch are the ATTITUDE convention in both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import sector_increment_deg
from groundstation.types import FlightState, RangeReading, Telemetry, wrap_angle_rad

UINT16_MAX = 65535  # OBSTACLE_DISTANCE: no reading in this sector


def room_yaw_from_ned_yaw(yaw_rad: float) -> float:
    """Yaw in the room frame from a NED yaw (clockwise from north), wrapped to (-pi, pi].

    The room's +x is north and yaw is counter-clockwise, so yaw_room = -yaw_ned. The map is
    its own inverse: `room_yaw_from_ned_yaw(yaw_room)` is the NED yaw.
    """
    return wrap_angle_rad(-yaw_rad)


def room_from_ned(north: float, east: float, down: float) -> tuple[float, float, float]:
    """A NED vector (position or velocity) in the room frame: (north, -east, -down).

    Its own inverse, like `room_yaw_from_ned_yaw`.
    """
    return north, -east, -down


def heading_frame(x_room: float, y_room: float, yaw_room_rad: float) -> tuple[float, float]:
    """A horizontal room-frame vector in the heading frame: (forward, left)."""
    c, s = math.cos(yaw_room_rad), math.sin(yaw_room_rad)
    return c * x_room + s * y_room, -s * x_room + c * y_room


_LANDED_STATES = {
    mavlink.MAV_LANDED_STATE_ON_GROUND: FlightState.LANDED,
    mavlink.MAV_LANDED_STATE_IN_AIR: FlightState.FLYING,
    mavlink.MAV_LANDED_STATE_TAKEOFF: FlightState.TAKING_OFF,
    mavlink.MAV_LANDED_STATE_LANDING: FlightState.LANDING,
}


@dataclass(frozen=True, slots=True)
class _Motion:
    """Where the velocities and the altitude of a sample come from, as received."""

    time_s: float
    altitude_m: float
    vz_mps: float
    vx_mps: float  # room frame (rotated by the yaw at sample time) or body frame
    vy_mps: float
    body_frame: bool


class TelemetryAssembler:
    """Merges one vehicle's latest messages into `Telemetry` samples.

    ATTITUDE gives the attitude; LOCAL_POSITION_NED (the autopilot's own estimate) gives the
    altitude (-z) and the velocities, rotated into the heading frame with the latest yaw;
    without a LOCAL_POSITION_NED in the last `position_fresh_s`, OPTICAL_FLOW gives them
    instead: forward = flow_comp_m_x, left = -flow_comp_m_y, altitude = ground_distance, and
    the climb rate is the first difference of ground_distance on the vehicle's clock.
    HEARTBEAT gives the armed flag, SYS_STATUS the battery, EXTENDED_SYS_STATE the flight
    state; without EXTENDED_SYS_STATE the vehicle counts as flying when armed and above
    `flying_altitude_m`. A sample is produced on each ATTITUDE or velocity message once both
    kinds have been seen. LOCAL_POSITION_NED's position, in the room frame, is the sample's
    `position_room_m` while it is fresh; `handed_over` is the adapter's to set.
    """

    def __init__(self, *, flying_altitude_m: float = 0.3, position_fresh_s: float = 1.0,
                 ) -> None:
        self._flying_altitude_m = flying_altitude_m
        self._position_fresh_s = position_fresh_s
        self._attitude: Any = None
        self._attitude_s = 0.0
        self._motion: _Motion | None = None
        self._position_s = -math.inf
        self._position_room_m: tuple[float, float, float] | None = None
        self.handed_over = False
        self._flow: tuple[int, float] | None = None  # (time_usec, ground_distance) of the last
        self._armed = False
        self._emergency = False
        self._battery_pct: float | None = None
        self._landed_state: FlightState | None = None

    @property
    def yaw_ned_rad(self) -> float | None:
        """The latest NED yaw, for north-aligned range sweeps."""
        return None if self._attitude is None else float(self._attitude.yaw)

    @property
    def tilt_rad(self) -> tuple[float, float]:
        """The latest (roll, pitch); zeros before any ATTITUDE."""
        att = self._attitude
        return (0.0, 0.0) if att is None else (float(att.roll), float(att.pitch))

    @property
    def landed_state(self) -> FlightState | None:
        """EXTENDED_SYS_STATE's state (None before one)."""
        return self._landed_state

    @property
    def armed(self) -> bool:
        return self._armed

    def update(self, message: Any, now_s: float) -> Telemetry | None:
        kind = message.get_type()
        if kind == "HEARTBEAT":
            self._armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self._emergency = message.system_status == mavlink.MAV_STATE_EMERGENCY
        elif kind == "SYS_STATUS":
            remaining = message.battery_remaining
            self._battery_pct = None if remaining < 0 else float(remaining)
        elif kind == "EXTENDED_SYS_STATE":
            self._landed_state = _LANDED_STATES.get(message.landed_state)
        elif kind == "ATTITUDE":
            self._attitude, self._attitude_s = message, now_s
            return self._sample()
        elif kind == "LOCAL_POSITION_NED":
            north, west, up = room_from_ned(message.vx, message.vy, message.vz)
            self._motion = _Motion(now_s, -float(message.z), up, north, west, body_frame=False)
            self._position_s = now_s
            self._position_room_m = room_from_ned(float(message.x), float(message.y),
                                                  float(message.z))
            return self._sample()
        elif kind == "OPTICAL_FLOW" and now_s - self._position_s > self._position_fresh_s:
            self._motion = self._flow_motion(message, now_s)
            return self._sample()
        return None

    def _flow_motion(self, message: Any, now_s: float) -> _Motion:
        previous = self._motion
        distance_m = float(message.ground_distance)
        if distance_m < 0:  # negative: distance unknown
            distance_m = previous.altitude_m if previous is not None else 0.0
        vz_mps = previous.vz_mps if previous is not None else 0.0
        if self._flow is not None and message.ground_distance >= 0:
            dt_s = (message.time_usec - self._flow[0]) * 1e-6
            if 0.0 < dt_s <= 1.0:
                vz_mps = (distance_m - self._flow[1]) / dt_s
        if message.ground_distance >= 0:
            self._flow = (int(message.time_usec), distance_m)
        return _Motion(now_s, distance_m, vz_mps, float(message.flow_comp_m_x),
                       -float(message.flow_comp_m_y), body_frame=True)

    def _sample(self) -> Telemetry | None:
        att, motion = self._attitude, self._motion
        if att is None or motion is None:
            return None
        # The sample is as old as its older part; the attitude, turned back along its rates
        # to that instant: ATTITUDE and the velocity stream arrive apart, and a heading one
        # period ahead of its stamp, while the drone turns at 3 rad/s, would place a range
        # sweep 0.1 rad off.
        time_s = min(self._attitude_s, motion.time_s)
        back_s = time_s - self._attitude_s
        yaw_room = room_yaw_from_ned_yaw(float(att.yaw) + float(att.yawspeed) * back_s)
        fresh = motion.time_s - self._position_s <= self._position_fresh_s
        if motion.body_frame:
            forward, left = motion.vx_mps, motion.vy_mps
        else:
            forward, left = heading_frame(motion.vx_mps, motion.vy_mps, yaw_room)
        return Telemetry(
            time_s=time_s,
            roll_rad=float(att.roll) + float(att.rollspeed) * back_s,
            pitch_rad=float(att.pitch) + float(att.pitchspeed) * back_s,
            yaw_rad=yaw_room,
            altitude_m=motion.altitude_m,
            vx_body_mps=forward,
            vy_body_mps=left,
            vz_mps=motion.vz_mps,
            battery_pct=self._battery_pct,
            armed=self._armed,
            flight_state=self._flight_state(motion.altitude_m),
            position_room_m=self._position_room_m if fresh else None,
            handed_over=self.handed_over,
        )

    def _flight_state(self, altitude_m: float) -> FlightState:
        if self._emergency:
            return FlightState.EMERGENCY
        if self._landed_state is not None:
            return self._landed_state
        flying = self._armed and altitude_m > self._flying_altitude_m
        return FlightState.FLYING if flying else FlightState.LANDED


def range_reading(message: Any, *, time_s: float, yaw_ned_rad: float | None,
                  ) -> RangeReading | None:
    """OBSTACLE_DISTANCE as a body-relative sweep; None for a north-aligned sweep before any
    attitude is known (it cannot be turned into the body frame yet).

    Sector i covers angle_offset + i * increment degrees, clockwise from forward (BODY_FRD)
    or from north; distances are centimetres, UINT16_MAX = no reading, max_distance + 1 =
    nothing seen, below min_distance = no reading.
    """
    if message.frame == mavlink.MAV_FRAME_BODY_FRD:
        reference_cw_rad = 0.0
    elif yaw_ned_rad is None:
        return None
    else:
        reference_cw_rad = -yaw_ned_rad  # north-aligned: subtract the heading
    increment_deg = sector_increment_deg(message)
    bearings: list[float] = []
    distances: list[float] = []
    clear: list[float] = []
    for i, distance_cm in enumerate(message.distances):
        sector_deg = message.angle_offset + i * increment_deg
        if i * increment_deg >= 360.0 or distance_cm == UINT16_MAX:
            continue
        bearing_rad = wrap_angle_rad(-(math.radians(sector_deg) + reference_cw_rad))
        if distance_cm > message.max_distance:
            clear.append(bearing_rad)
        elif distance_cm >= message.min_distance:
            bearings.append(bearing_rad)
            distances.append(distance_cm / 100.0)
    return RangeReading(
        time_s=time_s,
        bearings_rad=tuple(bearings),
        distances_m=tuple(distances),
        clear_bearings_rad=tuple(clear),
        min_range_m=message.min_distance / 100.0,
        max_range_m=message.max_distance / 100.0,
        sector_width_rad=math.radians(increment_deg),
    )
