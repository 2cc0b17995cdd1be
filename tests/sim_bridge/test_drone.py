"""The simulated drone's core in lockstep: phases, commands, truth, failsafes, determinism."""

from __future__ import annotations

import json
import math

import pytest

from groundstation.types import Command
from sim_bridge.drone import CommandVerdict, SimDrone, VehiclePhase
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import armed, colliding, fly_to_hover, make_drone, phase


def _hold(sim: SimDrone, command: Command, seconds: float, every_s: float = 0.05) -> None:
    """Keep sending `command` (as a ground station would) for `seconds`."""
    end = sim.time_s + seconds
    while sim.time_s < end - 1e-9:
        sim.set_stick(command)
        sim.step_to(min(end, sim.time_s + every_s))


def test_takeoff_needs_arming_then_climbs_without_overshoot(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario())
    assert sim.takeoff().verdict is CommandVerdict.TEMPORARILY_REJECTED
    assert sim.arm().verdict is CommandVerdict.ACCEPTED
    assert sim.takeoff(height_m=9.0).verdict is CommandVerdict.DENIED
    assert sim.takeoff().verdict is CommandVerdict.ACCEPTED
    assert sim.takeoff().verdict is CommandVerdict.ACCEPTED  # a retry while taking off
    peak = 0.0
    while phase(sim) is VehiclePhase.TAKING_OFF and sim.time_s < 10:
        sim.step_to(sim.time_s + 0.05)
        peak = max(peak, sim.pose.z_m)
    assert phase(sim) is VehiclePhase.FLYING
    assert sim.pose.z_m == pytest.approx(1.2, abs=0.01)
    assert peak <= 1.2 + 0.005
    assert sim.time_s < 4.0
    assert sim.takeoff().verdict is CommandVerdict.TEMPORARILY_REJECTED  # already flying
    assert sim.disarm().verdict is CommandVerdict.TEMPORARILY_REJECTED  # not in the air


def test_landing_descends_disarms_and_ends_the_mission(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario())
    fly_to_hover(sim)
    assert sim.land().verdict is CommandVerdict.ACCEPTED
    z0, t0 = sim.pose.z_m, sim.time_s
    sim.step_to(t0 + 1.0)
    assert (z0 - sim.pose.z_m) == pytest.approx(0.35 * (1.0 - 0.1 - 0.23), abs=0.02)
    sim.step_to(t0 + 5.0)
    assert phase(sim) is VehiclePhase.LANDED and not armed(sim)
    assert not sim.mission_complete or sim.time_s - t0 > 2.0
    sim.step_to(sim.time_s + 2.0)
    assert sim.mission_complete
    kinds = [e.kind for e in sim.events]
    assert kinds == ["armed", "taking_off", "flying", "landing", "landed"]


def test_collision_with_an_unknown_obstacle_is_counted_once(write_scenario: ScenarioWriter) -> None:
    # Flying +x from (0.5, 0.5) meets obstacle 1 (x from 2.0) with the disc's edge at x = 1.8.
    sim = make_drone(write_scenario())
    fly_to_hover(sim)
    _hold(sim, Command(forward=0.1), 3.0)
    assert colliding(sim)  # the emulator's obstacles are ghosts by default
    _hold(sim, Command(forward=0.1), 1.3)
    assert not colliding(sim)  # through and out
    score = sim.score()
    assert score["collisions"] == 1
    assert score["collided_with"] == ["obstacle 1"]
    assert score["min_clearance_m"] < 0
    assert [e.kind for e in sim.events].count("collision") == 1
    json.dumps(score)  # JSON-ready


def test_crash_on_collision_drops_the_drone(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario("[sim]\ncrash_on_collision = true\n"))
    fly_to_hover(sim)
    _hold(sim, Command(forward=0.1), 3.0)
    assert sim.crashed and phase(sim) is VehiclePhase.LANDED and not armed(sim)
    assert sim.pose.z_m == 0.0


def test_reached_goal_is_judged_on_the_truth(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario(goal=(0.5, 2.0)))
    fly_to_hover(sim)
    assert not sim.score()["reached_goal"]
    _hold(sim, Command(left=0.1), 2.3)  # 0.727 m/s after the lag: about 1.5 m to +y
    _hold(sim, Command(), 3.0)
    score = sim.score()
    assert score["min_distance_to_goal_m"] < 0.15, score
    assert score["reached_goal"]
    assert score["distance_flown_m"] == pytest.approx(abs(sim.pose.y_m - 0.5), rel=0.01)
    assert score["max_tilt_deg"] == pytest.approx(
        math.degrees(math.atan(0.727 / 1.05 / 9.80665)), rel=0.05
    )


def test_stick_silence_hovers_within_one_second(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario())
    fly_to_hover(sim)
    _hold(sim, Command(forward=0.1), 3.0)
    last = sim.time_s - 0.05  # the last command was sent here
    sim.step_to(last + 0.99)
    assert sim.failsafes["stick_lost"] == 0
    sim.step_to(last + 1.01)
    assert sim.failsafes["stick_lost"] == 1 and sim.watchdog.stick_lost
    v_at_loss = sim.state.v_forward_mps
    sim.step_to(last + 1.01 + 0.1 + 1.05)  # dead time, then one time constant
    assert sim.state.v_forward_mps == pytest.approx(v_at_loss / math.e, rel=0.05)
    assert phase(sim) is VehiclePhase.FLYING  # hovering, not landing


def test_heartbeat_silence_lands_at_five_seconds(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario())
    fly_to_hover(sim)
    sim.step_to(20.0)  # no heartbeat ever seen: the failsafe is not armed yet (as ArduPilot)
    assert phase(sim) is VehiclePhase.FLYING
    for _ in range(5):
        sim.note_gcs_heartbeat()
        sim.step_to(sim.time_s + 1.0)
    last = sim.time_s - 1.0
    sim.step_to(last + 4.99)
    assert phase(sim) is VehiclePhase.FLYING
    sim.step_to(last + 5.02)
    assert phase(sim) is VehiclePhase.LANDING and sim.failsafes["gcs_lost"] == 1
    sim.note_gcs_heartbeat()  # the link coming back does not cancel the landing
    sim.step_to(sim.time_s + 6.0)
    assert phase(sim) is VehiclePhase.LANDED and not armed(sim)


def test_failsafes_can_be_switched_off(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(
        write_scenario("[sim.failsafe]\nstick_enabled = false\nheartbeat_enabled = false\n")
    )
    fly_to_hover(sim)
    sim.note_gcs_heartbeat()
    sim.set_stick(Command(yaw_ccw=0.1))
    sim.step_to(sim.time_s + 8.0)
    assert phase(sim) is VehiclePhase.FLYING and not sim.watchdog.stick_lost
    assert sim.state.yaw_rate_radps == pytest.approx(0.294, rel=0.01)


def test_low_battery_lands_and_refuses_to_arm(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario("[sim.battery]\nstart_pct = 10.6\ndrain_pct_per_min = 6.0\n"))
    fly_to_hover(sim)
    sim.step_to(sim.time_s + 2.0)
    assert phase(sim) is VehiclePhase.LANDING and sim.failsafes["battery_low"] == 1
    sim.step_to(sim.time_s + 5.0)
    assert phase(sim) is VehiclePhase.LANDED
    assert sim.arm().verdict is CommandVerdict.DENIED


def test_bad_sticks_are_rejected_and_counted(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario())
    fly_to_hover(sim)
    assert not sim.set_stick(Command(forward=math.nan))
    assert not sim.set_stick(Command(left=1.5))
    assert sim.rejected_sticks == 2
    assert sim.stick == Command()


def _scripted_flight(sim: SimDrone) -> list[tuple[float, ...]]:
    fly_to_hover(sim)
    return _script(sim)


def _script(sim: SimDrone) -> list[tuple[float, ...]]:
    """20 s of varied sticks with every sensor read; the true trajectory."""
    for k in range(40):
        sim.note_gcs_heartbeat()
        _hold(sim, Command(forward=0.1 * math.sin(k / 5), left=0.05, yaw_ccw=0.02), 0.5)
        sim.measure_flow()
        sim.measure_attitude()
        sim.scan_range()
    return [
        (p.t_s, p.x_m, p.y_m, p.z_m, p.roll_rad, p.pitch_rad, p.yaw_rad) for p in sim.trajectory()
    ]


NOISY = """
[sim.gusts]
enabled = true
[sim.drift]
enabled = true
[sim.velocity_noise]
enabled = true
[sim.attitude_noise]
enabled = true
[sim.range_sensor.noise]
enabled = true
[sim.camera.noise]
enabled = true
"""


def test_one_seed_gives_identical_trajectories(write_scenario: ScenarioWriter) -> None:
    path = write_scenario(NOISY)
    first = _scripted_flight(make_drone(path, seed=7))
    second = _scripted_flight(make_drone(path, seed=7))
    assert len(first) > 1000
    assert first == second  # bit for bit
    other = _scripted_flight(make_drone(path, seed=8))
    assert other != first


def test_the_camera_never_changes_the_trajectory(write_scenario: ScenarioWriter) -> None:
    path = write_scenario(NOISY)
    without = _scripted_flight(make_drone(path, seed=3))
    sim = make_drone(path, seed=3, camera=True)
    fly_to_hover(sim)
    for _ in range(5):
        assert sim.capture_frame() is not None
    assert _script(sim) == without
