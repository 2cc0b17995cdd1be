"""The estimator against a known truth: delayed fixes, biased velocities, a wrong heading."""

from __future__ import annotations

import math

import numpy as np
import pytest

from groundstation.flight.estimator import EstimatorParams, PoseEstimator
from groundstation.types import wrap_angle_rad

TELEMETRY_DT_S = 1 / 60
FIX_EVERY = 4  # a fix every 4th telemetry sample (15 Hz)


def fly_circle(
    estimator: PoseEstimator,
    *,
    duration_s: float,
    fix_delay_s: float,
    velocity_bias_mps: float = 0.0,
    heading_bias_rad: float = 0.0,
    fixes_until_s: float = math.inf,
) -> list[float]:
    """A truth on a circle of 1 m at 0.3 m/s; returns the position error after each step."""
    radius_m, speed_mps = 1.0, 0.3
    omega = speed_mps / radius_m
    pending: list[tuple[float, float, float, float]] = []
    errors: list[float] = []
    for k in range(int(duration_s / TELEMETRY_DT_S)):
        t = k * TELEMETRY_DT_S
        angle = omega * t
        x, y = radius_m * math.cos(angle), radius_m * math.sin(angle)
        yaw = angle + math.pi / 2  # flying forward along the circle
        estimator.on_telemetry(t, speed_mps + velocity_bias_mps, 0.0, yaw + heading_bias_rad)
        if k % FIX_EVERY == 0 and t < fixes_until_s:
            pending.append((t, x, y, yaw))
        while pending and pending[0][0] <= t - fix_delay_s:
            estimator.on_fix(*pending.pop(0))
        est = estimator.estimate(t)
        if est is not None:
            errors.append(math.hypot(est.x_m - x, est.y_m - y))
    return errors


def test_delayed_fixes_are_matched_to_their_capture_time() -> None:
    errors = fly_circle(PoseEstimator(), duration_s=20, fix_delay_s=0.12)
    assert max(errors[60:]) < 0.01


def test_velocity_bias_is_absorbed() -> None:
    errors = fly_circle(PoseEstimator(), duration_s=20, fix_delay_s=0.1, velocity_bias_mps=0.05)
    assert float(np.percentile(errors[120:], 95)) < 0.02


def test_heading_offset_is_learned_from_fixes() -> None:
    estimator = PoseEstimator()
    errors = fly_circle(estimator, duration_s=20, fix_delay_s=0.1, heading_bias_rad=0.3)
    assert float(np.percentile(errors[300:], 95)) < 0.02
    est = estimator.estimate(20.0)
    assert est is not None
    truth_yaw = 0.3 * 20.0 + math.pi / 2
    assert abs(math.remainder(est.yaw_rad - truth_yaw, math.tau)) < 0.02


def test_without_fixes_the_estimate_ages_and_uncertainty_grows() -> None:
    estimator = PoseEstimator(EstimatorParams(stale_after_s=0.2))
    fly_circle(estimator, duration_s=5, fix_delay_s=0.05, fixes_until_s=3.0)
    est = estimator.estimate(5.0)
    assert est is not None
    assert not est.fresh
    assert est.fix_age_s > 1.9
    assert est.sigma_m > 0.05


def test_non_finite_and_out_of_order_inputs_are_dropped_and_counted() -> None:
    estimator = PoseEstimator()
    assert estimator.estimate(0.0) is None
    estimator.on_telemetry(0.0, 0.0, 0.0, 0.0)
    assert estimator.on_fix(0.0, 1.0, 2.0, 0.5)
    estimator.on_telemetry(0.1, math.nan, 0.0, 0.0)
    estimator.on_telemetry(0.1, 0.0, math.inf, 0.0)
    estimator.on_telemetry(0.05, 0.0, 0.0, 0.0)  # fine
    estimator.on_telemetry(0.01, 0.0, 0.0, 0.0)  # backwards in time
    assert not estimator.on_fix(0.05, math.nan, 2.0, 0.0)
    assert not estimator.on_fix(0.05, 1.0, 2.0, 0.0, quality=0.0)
    assert not estimator.on_fix(-5.0, 1.0, 2.0, 0.0)  # older than the kept history
    assert estimator.rejected == 6
    est = estimator.estimate(0.1)
    assert est is not None
    assert (est.x_m, est.y_m) == (1.0, 2.0)
    assert all(math.isfinite(v) for v in (est.x_m, est.y_m, est.yaw_rad, est.sigma_m))


def test_pose_at_a_past_time_comes_from_the_history() -> None:
    estimator = PoseEstimator()
    assert estimator.pose_at(0.0) is None
    for k in range(31):  # 0.5 m/s forward along +x for 0.5 s
        estimator.on_telemetry(k / 60, 0.5, 0.0, 0.0)
    assert estimator.on_fix(0.0, 1.0, 2.0, 0.0)
    past = estimator.pose_at(0.25)
    assert past is not None
    # Trapezoids from rest: the first interval counts half its speed.
    assert past == pytest.approx((1.0 + 0.5 * 0.25 - 0.5 / 120, 2.0, 0.0), abs=1e-9)
    now = estimator.estimate(0.5)
    assert now is not None and estimator.pose_at(0.5) == pytest.approx(
        (now.x_m, now.y_m, now.yaw_rad))
    assert estimator.pose_at(math.nan) is None


def test_the_turn_rate_comes_from_the_heading_history() -> None:
    estimator = PoseEstimator()
    assert estimator.turn_rate_at(1.0) == 0.0  # nothing kept yet
    for k in range(31):  # turning at 2 rad/s through +-pi, 30 samples a second
        estimator.on_telemetry(k / 30, 0.0, 0.0, wrap_angle_rad(3.0 + 2.0 * k / 30))
    assert estimator.turn_rate_at(0.5) == pytest.approx(2.0)
    assert estimator.turn_rate_at(5.0) == pytest.approx(2.0)  # the newest part of the history
    assert estimator.turn_rate_at(math.nan) == 0.0


def test_a_velocity_that_stopped_arriving_is_not_flown_on_for_ever() -> None:
    estimator = PoseEstimator(EstimatorParams(max_extrapolation_s=0.2))
    for k in range(31):
        estimator.on_telemetry(k / 60, 0.5, 0.0, 0.0)
    estimator.on_fix(0.5, 0.0, 0.0, 0.0)
    soon, later = estimator.estimate(0.6), estimator.estimate(3.0)
    assert soon is not None and later is not None
    assert soon.x_m == pytest.approx(0.05, abs=1e-9)
    assert later.x_m == pytest.approx(0.1, abs=1e-9)  # 0.2 s of extrapolation at most
    assert later.sigma_m > soon.sigma_m  # while the uncertainty keeps growing
