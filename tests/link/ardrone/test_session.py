"""The AR.Drone session rules, pure: CONFIG rounds, the motion hold, take-off, telemetry."""

from __future__ import annotations

from groundstation.link.ardrone.at import HOVER_PCMD, Config, pcmd_from_command
from groundstation.link.ardrone.navdata import (
    ConfigHandshake,
    ControlState,
    DemoData,
    DroneState,
    Navdata,
)
from groundstation.link.ardrone.session import (
    ConfigRounds,
    MotionHold,
    TakeoffStart,
    found_flying,
    takeoff_refusal,
    takeoff_settled,
    takeoff_start,
    telemetry_from_navdata,
)
from groundstation.types import Command, FlightState

BOOTSTRAP = DroneState.NAVDATA_BOOTSTRAP
DEMO = DroneState.NAVDATA_DEMO


def navdata(state: DroneState, control: ControlState | None = ControlState.LANDED) -> Navdata:
    demo = None if control is None else DemoData(
        control_state=control, control_minor=0, battery_pct=70, roll_rad=0.1, pitch_rad=-0.2,
        yaw_rad=0.3, altitude_m=1.1, vx_body_mps=0.4, vy_body_mps=-0.5, vz_mps=0.05)
    return Navdata(state=state, sequence=1, vision_flag=0, demo=demo, option_tags=())


def test_the_motion_hold_repeats_the_command_then_hovers_when_the_caller_is_silent() -> None:
    hold = MotionHold(timeout_s=0.5)
    assert hold.pcmd(0.0) == (HOVER_PCMD, False)  # nothing yet: hover, no silence to report
    command = Command(forward=0.5, yaw_ccw=-0.2)
    hold.set(command, now_s=1.0)
    assert hold.pcmd(1.4) == (pcmd_from_command(command), False)
    assert not hold.caller_silent
    assert hold.pcmd(1.6) == (HOVER_PCMD, True)  # the caller has just gone silent
    assert hold.pcmd(1.7) == (HOVER_PCMD, False) and hold.caller_silent


def test_take_off_starts_from_what_navdata_reports() -> None:
    assert takeoff_start(navdata(DEMO, ControlState.LANDED)) is TakeoffStart.FROM_GROUND
    assert takeoff_start(navdata(DEMO, ControlState.TRANS_TAKEOFF)) is TakeoffStart.TAKING_OFF
    assert takeoff_start(navdata(DEMO, ControlState.FLYING)) is TakeoffStart.FLYING
    assert takeoff_start(navdata(DEMO, ControlState.TRANS_LANDING)) is TakeoffStart.LANDING
    low = navdata(DEMO | DroneState.LOW_BATTERY)
    assert takeoff_refusal(low.state) == "battery too low (navdata VBAT_LOW)"
    assert takeoff_settled(low) and not takeoff_settled(navdata(DEMO))
    assert takeoff_refusal(DEMO) is None


def test_a_drone_found_in_the_air_keeps_flying_unless_it_is_landing() -> None:
    assert found_flying(navdata(DEMO, ControlState.HOVERING))
    assert not found_flying(navdata(DEMO, ControlState.TRANS_LANDING))
    assert not found_flying(navdata(DEMO | DroneState.EMERGENCY, ControlState.FLYING))
    assert not found_flying(navdata(DEMO, ControlState.LANDED))


def test_demo_packets_become_telemetry_at_the_receive_time() -> None:
    sample = telemetry_from_navdata(navdata(DEMO, ControlState.FLYING), time_s=12.5)
    assert sample is not None
    assert (sample.time_s, sample.battery_pct, sample.armed) == (12.5, 70.0, True)
    assert sample.flight_state is FlightState.FLYING
    assert telemetry_from_navdata(navdata(BOOTSTRAP, control=None), time_s=1.0) is None


def test_config_rounds_run_once_then_again_when_the_drone_is_back_in_bootstrap() -> None:
    configs = [Config("general:navdata_demo", "TRUE")]
    rounds = ConfigRounds(configs, ConfigHandshake(ack_timeout_s=0.5, attempts=1))
    first = rounds.poll(navdata(BOOTSTRAP, control=None), now_s=0.0)
    assert first.commands and not first.started_again and not first.done
    rounds.poll(navdata(BOOTSTRAP | DroneState.COMMAND_ACK, control=None), now_s=0.1)
    done = rounds.poll(navdata(DEMO), now_s=0.2)  # ACK cleared, demo packets flow
    assert done.done and not done.failed
    assert not rounds.poll(navdata(DEMO), now_s=0.3).done  # a round ends once
    again = rounds.poll(navdata(BOOTSTRAP, control=None), now_s=5.0)
    assert again.started_again and again.commands
    failed = rounds.poll(navdata(BOOTSTRAP, control=None), now_s=6.0)  # never acknowledged
    assert list(failed.failed) == configs and not failed.done
