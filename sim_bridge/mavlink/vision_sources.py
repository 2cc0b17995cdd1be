"""Whether the autopilot's parameters let it fuse the vision fixes, and what its pre-arm
checks say about its estimator sources: the part of ArduPilot's EKF3 source selection
(`AP_NavEKF_Source`, `AP_VisualOdom`) and of PX4's EKF2 (`EKF2_EV_CTRL`) a ground station
flying on external vision meets.

The emulated vehicle has no GPS, beacon or wheel encoder: its only horizontal position
source is the fixes (VISION_POSITION_ESTIMATE / ODOMETRY); its height is the range finder's
whatever the height source says, and its heading the attitude's whatever the yaw source says.
- ArduPilot fuses a fix only with `VISO_TYPE` > 0 (else the message is not even read) and
  `EK3_SRC1_POSXY` = 6 (ExternalNav). `source_failures` is `AP_NavEKF_Source::pre_arm_check`
  for a mode that needs a position: a GPS source (the firmware defaults') fails with "AHRS:
  EK3 sources require GPS", an ExternalNav one without `VISO_TYPE` with "... VisualOdom".
- PX4 fuses a fix only with `EKF2_EV_CTRL` bit 0 (horizontal position).
"""

from __future__ import annotations

from sim_bridge.mavlink.parameters import ParameterTable

EXTNAV = 6  # EK3_SRC*: ExternalNav
GPS = 3  # EK3_SRC* position and velocity: GPS
GPS_YAWS = (2, 3)  # EK3_SRC1_YAW: GPS, GPS with compass fallback
EV_CTRL_HPOS = 1  # EKF2_EV_CTRL bit 0: fuse the vision horizontal position
ARDUPILOT_SOURCES = ("EK3_SRC1_POSXY", "EK3_SRC1_VELXY", "EK3_SRC1_POSZ", "EK3_SRC1_VELZ")


def fuses_vision(autopilot: str, parameters: ParameterTable) -> bool:
    """Whether a vision fix moves the estimate (the generic vehicle fuses none)."""
    if autopilot == "ardupilot":
        return (parameters.get("VISO_TYPE") > 0
                and int(parameters.get("EK3_SRC1_POSXY")) == EXTNAV)
    if autopilot == "px4":
        return bool(int(parameters.get("EKF2_EV_CTRL")) & EV_CTRL_HPOS)
    return False


def source_failures(autopilot: str, parameters: ParameterTable) -> list[str]:
    """ArduPilot's source pre-arm failure (at most one, as the firmware reports the first)."""
    if autopilot != "ardupilot":
        return []
    sources = [int(parameters.get(name)) for name in ARDUPILOT_SOURCES]
    yaw = int(parameters.get("EK3_SRC1_YAW"))
    if GPS in sources or yaw in GPS_YAWS:
        return ["AHRS: EK3 sources require GPS"]
    if (EXTNAV in sources or yaw == EXTNAV) and parameters.get("VISO_TYPE") <= 0:
        return ["AHRS: EK3 sources require VisualOdom"]
    return []
