"""The `[sim]` table of a scenario file: every parameter of the simulated drone.

Each field default here IS the documented default (docs/sim_bridge.md lists them all, and a
test keeps the two in step). A scenario without a `[sim]` table flies the defaults. Every
disturbance and sensor imperfection is a sub-table with an `enabled` switch, off by default
except the battery, so a scenario turns one on with a single line and gets realistic
magnitudes:

    [sim.gusts]
    enabled = true

Build it with `sim_config_from_scenario(scenario)`, which names the file and key of any
mistake (a `ConfigError`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from groundstation.config import build, require
from groundstation.control.plant import PlantParams

if TYPE_CHECKING:
    from groundstation.localization.camera import CameraModel
    from groundstation.localization.pattern import FloorPattern
    from groundstation.scenario import Scenario

AUTOPILOTS = ("ardupilot", "px4", "generic")  # the MAVLink personalities
PARAM_PRESETS = ("indoor", "firmware")  # what the autopilot boots with (mavlink/parameters.py)
_VEHICLE_NAME = re.compile(r"[A-Za-z0-9_-]{1,32}")


def _positive(value: float, key: str) -> None:
    require(value > 0, key, "must be positive")


def _non_negative(value: float, key: str) -> None:
    require(value >= 0, key, "must not be negative")


@dataclass(frozen=True, slots=True)
class DriftParams:
    """A constant ground-velocity drift in the room frame (a draught, a slope in the flow)."""

    enabled: bool = False
    vx_mps: float = 0.05
    vy_mps: float = 0.0


@dataclass(frozen=True, slots=True)
class GustParams:
    """Gusts: a first-order Gauss-Markov ground-velocity disturbance per room axis."""

    enabled: bool = False
    std_mps: float = 0.08
    time_constant_s: float = 1.5

    def __post_init__(self) -> None:
        _non_negative(self.std_mps, "std_mps")
        _positive(self.time_constant_s, "time_constant_s")


@dataclass(frozen=True, slots=True)
class VelocityNoiseParams:
    """White noise on the measured body velocities (OPTICAL_FLOW flow_comp_m_x/y)."""

    enabled: bool = False
    std_mps: float = 0.03

    def __post_init__(self) -> None:
        _non_negative(self.std_mps, "std_mps")


@dataclass(frozen=True, slots=True)
class AltitudeNoiseParams:
    """White noise on the measured height above the floor (OPTICAL_FLOW ground_distance)."""

    enabled: bool = False
    std_m: float = 0.01

    def __post_init__(self) -> None:
        _non_negative(self.std_m, "std_m")


@dataclass(frozen=True, slots=True)
class AttitudeNoiseParams:
    """White noise on the reported roll, pitch and yaw (ATTITUDE)."""

    enabled: bool = False
    std_rad: float = 0.005

    def __post_init__(self) -> None:
        _non_negative(self.std_rad, "std_rad")


@dataclass(frozen=True, slots=True)
class BatteryParams:
    """A battery that drains linearly while armed (AR.Drone 2.0: about 12 minutes of flight)."""

    enabled: bool = True
    start_pct: float = 100.0
    drain_pct_per_min: float = 8.0
    full_v: float = 12.6
    empty_v: float = 10.5

    def __post_init__(self) -> None:
        require(0 < self.start_pct <= 100, "start_pct", "must be in (0, 100]")
        _non_negative(self.drain_pct_per_min, "drain_pct_per_min")
        require(0 < self.empty_v < self.full_v, "empty_v", "must be positive and below full_v")


@dataclass(frozen=True, slots=True)
class CameraNoiseParams:
    """Additive Gaussian sensor noise, in grey levels (0..255)."""

    enabled: bool = False
    std_grey: float = 6.0

    def __post_init__(self) -> None:
        _non_negative(self.std_grey, "std_grey")


@dataclass(frozen=True, slots=True)
class CameraBlurParams:
    """Gaussian defocus blur."""

    enabled: bool = False
    sigma_px: float = 1.0

    def __post_init__(self) -> None:
        _positive(self.sigma_px, "sigma_px")


@dataclass(frozen=True, slots=True)
class CameraExposureParams:
    """Exposure (gain) swinging as gain = 1 + amplitude * sin(2 pi t / period_s)."""

    enabled: bool = False
    amplitude: float = 0.3
    period_s: float = 7.0

    def __post_init__(self) -> None:
        require(0 <= self.amplitude < 1, "amplitude", "must be in [0, 1)")
        _positive(self.period_s, "period_s")


@dataclass(frozen=True, slots=True)
class CameraDropParams:
    """Frames lost before they are served, each independently with probability `rate`."""

    enabled: bool = False
    rate: float = 0.05

    def __post_init__(self) -> None:
        require(0 <= self.rate <= 1, "rate", "must be in [0, 1]")


@dataclass(frozen=True, slots=True)
class CameraParams:
    """The bottom camera (intrinsics: the localization core's CameraModel defaults)."""

    enabled: bool = True
    frame_rate_hz: float = 30.0
    jpeg_quality: int = 85
    noise: CameraNoiseParams = CameraNoiseParams()
    blur: CameraBlurParams = CameraBlurParams()
    exposure: CameraExposureParams = CameraExposureParams()
    drops: CameraDropParams = CameraDropParams()

    def __post_init__(self) -> None:
        require(0 < self.frame_rate_hz <= 120, "frame_rate_hz", "must be in (0, 120]")
        require(1 <= self.jpeg_quality <= 100, "jpeg_quality", "must be in 1..100")


@dataclass(frozen=True, slots=True)
class RangeNoiseParams:
    """White noise on every range reading."""

    enabled: bool = False
    std_m: float = 0.02

    def __post_init__(self) -> None:
        _non_negative(self.std_m, "std_m")


@dataclass(frozen=True, slots=True)
class RangeSensorParams:
    """The front-facing range sensor (OBSTACLE_DISTANCE), centred on the forward axis.

    `range_m` absent means the scenario's `[sensing] range_m`. Obstacles are taken as
    floor-to-ceiling boxes; the sensor stays level (tilt is ignored).
    """

    enabled: bool = True
    fov_deg: float = 90.0
    range_m: float | None = None
    min_range_m: float = 0.05
    sectors: int = 18
    rays_per_sector: int = 3
    sees_walls: bool = True
    noise: RangeNoiseParams = RangeNoiseParams()

    def __post_init__(self) -> None:
        require(0 < self.fov_deg <= 360, "fov_deg", "must be in (0, 360]")
        require(self.range_m is None or self.range_m > 0, "range_m", "must be positive")
        _non_negative(self.min_range_m, "min_range_m")
        require(1 <= self.sectors <= 72, "sectors", "must be in 1..72 (OBSTACLE_DISTANCE)")
        require(1 <= self.rays_per_sector <= 16, "rays_per_sector", "must be in 1..16")


@dataclass(frozen=True, slots=True)
class FailsafeParams:
    """Vehicle-side failsafes, as the real autopilots have them."""

    stick_enabled: bool = True
    stick_timeout_s: float = 1.0  # no MANUAL_CONTROL for this long: hover (zero inputs)
    heartbeat_enabled: bool = True
    heartbeat_timeout_s: float = 5.0  # no GCS HEARTBEAT for this long: land (ArduCopter)
    battery_enabled: bool = True
    battery_land_pct: float = 10.0  # land below this charge; arming is refused below it

    def __post_init__(self) -> None:
        _positive(self.stick_timeout_s, "stick_timeout_s")
        _positive(self.heartbeat_timeout_s, "heartbeat_timeout_s")
        require(0 <= self.battery_land_pct < 100, "battery_land_pct", "must be in [0, 100)")


@dataclass(frozen=True, slots=True)
class MavlinkParams:
    """Default stream rates (SET_MESSAGE_INTERVAL changes them at run time); 0 = not sent."""

    heartbeat_rate_hz: float = 1.0
    sys_status_rate_hz: float = 1.0
    attitude_rate_hz: float = 30.0
    optical_flow_rate_hz: float = 30.0
    obstacle_distance_rate_hz: float = 10.0
    extended_sys_state_rate_hz: float = 1.0
    video_stream_information_rate_hz: float = 1.0
    peer_timeout_s: float = 10.0  # a ground station silent this long stops getting telemetry
    gcs_system_id: int = 255  # the ground station obeyed (ardupilot: its SYSID_MYGCS instead)
    autopilot: str = "ardupilot"  # who the vehicle is: "ardupilot", "px4" or "generic"
    params_preset: str = "indoor"  # its parameters at boot: the indoor vision set-up or "firmware"

    def __post_init__(self) -> None:
        for name in (
            "heartbeat_rate_hz",
            "sys_status_rate_hz",
            "attitude_rate_hz",
            "optical_flow_rate_hz",
            "obstacle_distance_rate_hz",
            "extended_sys_state_rate_hz",
            "video_stream_information_rate_hz",
        ):
            require(0 <= getattr(self, name) <= 200, name, "must be in [0, 200]")
        _positive(self.peer_timeout_s, "peer_timeout_s")
        require(1 <= self.gcs_system_id <= 255, "gcs_system_id", "must be in 1..255")
        require(self.autopilot in AUTOPILOTS, "autopilot",
                f"must be one of {', '.join(AUTOPILOTS)}")
        require(self.params_preset in PARAM_PRESETS, "params_preset",
                f"must be one of {', '.join(PARAM_PRESETS)}")


@dataclass(frozen=True, slots=True)
class TruthParams:
    """Ground truth: how often it is recorded (trajectory) and published (zenoh)."""

    record_rate_hz: float = 50.0
    publish_rate_hz: float = 20.0

    def __post_init__(self) -> None:
        _positive(self.record_rate_hz, "record_rate_hz")
        _positive(self.publish_rate_hz, "publish_rate_hz")


@dataclass(frozen=True, slots=True)
class SimConfig:
    """The simulated drone. `takeoff_height_m` absent means the mission's `altitude_m`."""

    vehicle: str = "drone1"  # zenoh keys sim/<vehicle>/...
    system_id: int = 1
    component_id: int = 1
    seed: int = 0
    physics_rate_hz: float = 200.0
    plant: PlantParams = field(default_factory=PlantParams)  # eq. (1), may differ from the GS's
    start_yaw_rad: float = 0.0
    takeoff_height_m: float | None = None
    takeoff_gain_per_m: float = 2.0  # take-off altitude loop: command per metre of error
    takeoff_rate_gain_per_mps: float = 0.3  # ... minus this per m/s of climb rate (damping)
    takeoff_tolerance_m: float = 0.01  # take-off ends within this, climbing < 1 cm/s
    land_speed_mps: float = 0.35
    max_altitude_m: float = 3.0
    disc_radius_m: float = 0.20  # the drone as a disc for collisions (indoor hull: ~0.26)
    crash_on_collision: bool = False  # true: a collision drops the drone (lands and disarms)
    goal_tolerance_m: float = 0.15
    mission_end_after_landed_s: float = 2.0  # landed and disarmed after a flight this long
    drift: DriftParams = DriftParams()
    gusts: GustParams = GustParams()
    velocity_noise: VelocityNoiseParams = VelocityNoiseParams()
    altitude_noise: AltitudeNoiseParams = AltitudeNoiseParams()
    attitude_noise: AttitudeNoiseParams = AttitudeNoiseParams()
    battery: BatteryParams = BatteryParams()
    camera: CameraParams = CameraParams()
    range_sensor: RangeSensorParams = RangeSensorParams()
    failsafe: FailsafeParams = FailsafeParams()
    mavlink: MavlinkParams = MavlinkParams()
    truth: TruthParams = TruthParams()

    def __post_init__(self) -> None:
        require(
            _VEHICLE_NAME.fullmatch(self.vehicle) is not None,
            "vehicle",
            "must be 1-32 letters, digits, '_' or '-' (it is part of zenoh keys)",
        )
        require(1 <= self.system_id <= 254, "system_id", "must be in 1..254")
        require(1 <= self.component_id <= 255, "component_id", "must be in 1..255")
        require(self.seed >= 0, "seed", "must not be negative")
        require(50 <= self.physics_rate_hz <= 2000, "physics_rate_hz", "must be in [50, 2000]")
        require(math.isfinite(self.start_yaw_rad), "start_yaw_rad", "must be finite")
        require(
            self.takeoff_height_m is None or 0.2 <= self.takeoff_height_m <= self.max_altitude_m,
            "takeoff_height_m",
            "must be in [0.2, max_altitude_m]",
        )
        _positive(self.takeoff_gain_per_m, "takeoff_gain_per_m")
        _non_negative(self.takeoff_rate_gain_per_mps, "takeoff_rate_gain_per_mps")
        _positive(self.takeoff_tolerance_m, "takeoff_tolerance_m")
        require(
            0 < self.land_speed_mps <= self.plant.altitude.gain,
            "land_speed_mps",
            "must be positive and at most the altitude plant's gain (full descent command)",
        )
        _positive(self.max_altitude_m, "max_altitude_m")
        _positive(self.disc_radius_m, "disc_radius_m")
        _positive(self.goal_tolerance_m, "goal_tolerance_m")
        _non_negative(self.mission_end_after_landed_s, "mission_end_after_landed_s")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.physics_rate_hz


def sim_config_from_scenario(scenario: Scenario) -> SimConfig:
    """Validate the scenario's raw `[sim]` table (absent: all defaults) into a SimConfig."""
    return build(
        SimConfig, scenario.tables.get("sim", {}), source=str(scenario.source), where="sim"
    )


def floor_and_camera(scenario: Scenario) -> tuple[FloorPattern, CameraModel]:
    """The printed floor and the bottom camera of the scenario's `[localization]` tables
    (the localization core's defaults where absent): the emulator renders the same floor,
    through the same camera, that the ground station reads."""
    from groundstation.localization.settings import LocalizationConfig

    tables = scenario.tables.get("localization", {})
    loc = build(LocalizationConfig, tables, source=str(scenario.source), where="localization")
    return loc.pattern, loc.camera
