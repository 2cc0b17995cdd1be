"""The vehicle's own position estimate: vision fixes fused with flow and IMU, delay-compensated,
stale without fixes; what the autopilots' EKFs give a vehicle flying indoors."""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from sim_bridge.mavlink.external_nav import STALE_AFTER_S, VehicleEstimate
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import AutopilotGcs, InProcessGcs, make_drone


def _valid(estimate: VehicleEstimate) -> bool:
    return estimate.valid  # read through a call: mypy would keep a narrowed property


def _moving(estimate: VehicleEstimate, speed_mps: float, t0_s: float, t1_s: float,
            dt_s: float = 0.005) -> None:
    """Dead-reckon north at `speed_mps` from t0 to t1."""
    for k in range(round((t1_s - t0_s) / dt_s) + 1):
        estimate.propagate(t0_s + k * dt_s, speed_mps, 0.0, 0.0, 1.0, 0.0)


def test_the_estimate_is_valid_only_while_fixes_come() -> None:
    estimate = VehicleEstimate()
    _moving(estimate, 0.0, 0.0, 1.0)
    assert not _valid(estimate) and estimate.age_s == math.inf
    estimate.fuse(1.0, 1.0, 2.0, -1.0)  # the first fix is taken whole
    assert estimate.position_ned_m == (2.0, -1.0, -1.0) and _valid(estimate)
    _moving(estimate, 0.0, 1.0, 1.0 + STALE_AFTER_S)
    assert _valid(estimate)
    _moving(estimate, 0.0, 1.0 + STALE_AFTER_S, 1.1 + STALE_AFTER_S)
    assert not _valid(estimate) and estimate.age_s > STALE_AFTER_S
    estimate.fuse(2.2, 2.2, 5.0, 5.0)  # stale: reset, not blended
    assert estimate.position_ned_m[:2] == (5.0, 5.0)


def test_a_late_fix_is_compared_with_the_estimate_of_its_capture_time() -> None:
    estimate = VehicleEstimate()
    _moving(estimate, 1.0, 0.0, 0.5)
    estimate.fuse(0.5, 0.5, 0.5, 0.0)
    _moving(estimate, 1.0, 0.5, 1.0)
    # Taken at 0.9 s (north 0.9 m), arriving at 1.0 s: no innovation, the estimate stays right.
    estimate.fuse(1.0, 0.9, 0.9, 0.0)
    assert abs(estimate.position_ned_m[0] - 1.0) < 1e-9
    estimate.fuse(1.0, 0.9, 0.95, 0.0)  # 5 cm off at that time: a share of it, now
    assert estimate.position_ned_m[0] > 1.0


def test_over_the_wire_the_estimate_follows_the_fixes_and_the_flow(
        write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario("[sim.velocity_noise]\nenabled = true\n"))
    gcs = AutopilotGcs(sim, "ardupilot")
    gcs.takeoff_ardupilot()
    worst = 0.0
    record: list[tuple[float, Any]] = []
    setpoint = gcs.velocity(0.4, -0.2)
    for _ in range(8):  # fixes at 2 Hz only: the flow carries the estimate between them
        gcs.fix()
        gcs.fly(0.5, setpoint=setpoint, fixes=False, record=record)
        north, east, down = gcs.vehicle.estimate.position_ned_m
        worst = max(worst, math.hypot(north - sim.pose.x_m, east + sim.pose.y_m))
        assert abs(down + sim.pose.z_m) < 0.01
    assert worst < 0.02 and gcs.vehicle.estimate.valid
    vn, ve, _ = gcs.vehicle.estimate.velocity_ned_mps
    assert abs(vn - 0.4) < 0.1 and abs(ve + 0.2) < 0.1


def test_a_fix_stamped_in_another_clock_counts_as_now(write_scenario: ScenarioWriter) -> None:
    gcs = AutopilotGcs(make_drone(write_scenario()), "ardupilot")
    gcs.advance(1.0)
    unix_us = 1_765_000_000_000_000
    gcs.send(gcs.mav.vision_position_estimate_encode(unix_us, 1.5, 0.5, 0.0, 0, 0, 0))
    assert gcs.vehicle.estimate.valid and gcs.vehicle.estimate.position_ned_m[:2] == (1.5, 0.5)


def test_px4_fuses_vision_only_when_ekf2_ev_ctrl_says_so(write_scenario: ScenarioWriter) -> None:
    gcs = AutopilotGcs(make_drone(write_scenario()), "px4")
    gcs.vehicle.parameters.set("EKF2_EV_CTRL", 0)
    gcs.fly(1.0)
    assert gcs.vehicle.estimate.fixes == 0 and gcs.vehicle.mode_name == "ALTCTL"
    gcs.vehicle.parameters.set("EKF2_EV_CTRL", 15)
    gcs.fly(0.2)
    assert gcs.vehicle.estimate.valid and gcs.vehicle.mode_name == "POSCTL"


def test_the_generic_vehicle_has_no_estimate(write_scenario: ScenarioWriter) -> None:
    gcs = InProcessGcs(make_drone(write_scenario()))
    gcs.send(gcs.mav.vision_position_estimate_encode(0, 1.0, 1.0, 0.0, 0, 0, 0))
    gcs.send(gcs.mav.set_mode_encode(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4))
    assert not gcs.vehicle.estimate.valid and gcs.vehicle.mode_name == "landed"
    assert gcs.of_type("COMMAND_ACK") == []
