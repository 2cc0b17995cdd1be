"""The emulated AR.Drone firmware in lockstep, without sockets: AT in, navdata out.

A client here is an `AtWriter` whose datagrams go straight into `ArdroneVehicle.receive_at`
and a list that collects the navdata; the SimDrone's clock moves only when the test says.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pytest

from groundstation.link.ardrone.at import (
    AtCommand,
    AtWriter,
    Config,
    ControlMode,
    Ctrl,
    Pcmd,
    Ref,
    config,
    pcmd_from_command,
)
from groundstation.link.ardrone.navdata import (
    ControlState,
    DroneState,
    Navdata,
    parse_navdata,
)
from groundstation.link.ardrone.options import (
    TAG_RANGE_SWEEP,
    TAG_TIME,
    decode_range_option,
    decode_time_option,
    option_data,
)
from groundstation.link.ardrone.session import navdata_configs
from groundstation.scenario import load_scenario
from groundstation.types import HOVER, Command
from sim_bridge.ardrone import endpoint as ardrone_endpoint
from sim_bridge.ardrone.firmware import ArdroneVehicle
from sim_bridge.clock import LockstepClock
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import SimDrone, VehiclePhase
from sim_bridge.runner import Runner
from tests.sim_bridge.ardrone_emulator import FIG14, com_lost, in_emergency, same, scenario_file
from tests.sim_bridge.helpers import phase

CLIENT = ("127.0.0.1", 40000)
KEEPALIVE_S = 1 / 30


class Firmware:
    """An `ArdroneVehicle` on a lockstep clock, with a client that talks to it."""

    def __init__(self, scenario: Path = FIG14) -> None:
        loaded = load_scenario(scenario)
        self.sim = SimDrone(loaded, sim_config_from_scenario(loaded), seed=2, camera=False)
        self.runner = Runner(self.sim)
        self.clock = LockstepClock()
        self.runner.use_lockstep(self.clock)
        self.navdata: list[tuple[float, bytes]] = []
        self.vehicle = ArdroneVehicle(
            self.sim, send_navdata=lambda packet, addr: self.navdata.append(
                (self.sim.time_s, packet)), now=self.runner.sync)
        self.runner.add(self.vehicle)
        self.writer = AtWriter()
        self.fly = False
        self.pcmd: Pcmd = pcmd_from_command(HOVER)

    def send(self, *commands: AtCommand) -> None:
        for datagram in self.writer.pack(commands):
            self.vehicle.receive_at(datagram)

    def keepalive(self, seconds: float) -> None:
        """REF + PCMD every 30 ms, as the ground station's keep-alive sends them."""
        for _ in range(round(seconds / KEEPALIVE_S)):
            self.send(Ref(takeoff=self.fly), self.pcmd)
            self.clock.advance(KEEPALIVE_S)

    def silent(self, seconds: float) -> None:
        self.clock.advance(seconds)

    def latest(self) -> Navdata:
        parsed = parse_navdata(self.navdata[-1][1])
        assert isinstance(parsed, Navdata), parsed
        return parsed

    def configure(self, *configs: Config) -> None:
        """Each CONFIG, then CTRL 5 once the ACK bit shows (the handshake, by hand)."""
        for item in configs:
            self.send(item)
            self.keepalive(0.1)
            assert self.latest().state & DroneState.COMMAND_ACK
            self.send(Ctrl(ControlMode.ACK))
            self.keepalive(0.1)
            assert not self.latest().state & DroneState.COMMAND_ACK

    def take_off(self) -> None:
        self.vehicle.receive_wake_up(CLIENT)
        self.configure(*navdata_configs())
        self.fly = True
        self.keepalive(5.0)
        assert self.sim.phase is VehiclePhase.FLYING


@pytest.fixture
def firmware() -> Firmware:
    return Firmware()


def test_bootstrap_until_demo_mode_then_demo_time_and_range_at_15_hz(firmware: Firmware) -> None:
    firmware.vehicle.receive_wake_up(CLIENT)
    firmware.keepalive(1.0)
    boot = firmware.latest()
    assert boot.state & DroneState.NAVDATA_BOOTSTRAP and boot.demo is None
    assert len(firmware.navdata[-1][1]) == 24  # header and checksum only (spec V5)
    firmware.configure(*navdata_configs())
    firmware.navdata.clear()
    firmware.keepalive(1.0)
    assert len(firmware.navdata) == 15
    demo = firmware.latest()
    assert demo.state & DroneState.NAVDATA_DEMO and not demo.state & DroneState.NAVDATA_BOOTSTRAP
    assert demo.demo is not None and demo.demo.control_state == ControlState.LANDED
    sent_s, packet = firmware.navdata[-1]
    time_data = option_data(packet, TAG_TIME)
    assert time_data is not None
    assert decode_time_option(time_data) == pytest.approx(sent_s, abs=1e-6)
    sweep_data = option_data(packet, TAG_RANGE_SWEEP)
    assert sweep_data is not None
    sweep = decode_range_option(sweep_data, time_s=0.0)
    assert sweep is not None and sweep.max_range_m == pytest.approx(1.0)  # [sensing] range_m
    assert demo.option_tags == (0, TAG_TIME, TAG_RANGE_SWEEP)


def test_take_off_is_a_rising_edge_so_a_failsafe_landing_stays_down(firmware: Firmware) -> None:
    firmware.take_off()
    assert firmware.latest().demo.control_state == ControlState.HOVERING  # type: ignore[union-attr]
    firmware.sim.land()  # a failsafe of the drone's own
    firmware.keepalive(5.0)  # the client still says "fly"
    assert phase(firmware.sim) is VehiclePhase.LANDED
    firmware.fly = False
    firmware.keepalive(0.1)
    firmware.fly = True
    firmware.keepalive(0.1)
    assert phase(firmware.sim) is VehiclePhase.TAKING_OFF
    counters = firmware.vehicle.counters
    assert counters.takeoffs == 2


def test_clearing_the_take_off_bit_lands_and_an_edge_while_landing_is_ignored(
        firmware: Firmware) -> None:
    firmware.take_off()
    firmware.fly = False
    firmware.keepalive(0.2)
    assert phase(firmware.sim) is VehiclePhase.LANDING
    firmware.fly = True
    firmware.keepalive(4.0)
    assert phase(firmware.sim) is VehiclePhase.LANDED
    assert firmware.vehicle.counters.takeoff_edges_ignored == 1


def test_the_emergency_bit_toggles_on_its_rising_edge(firmware: Firmware) -> None:
    firmware.take_off()
    for _ in range(5):  # held high for several REFs: one toggle
        firmware.send(Ref(takeoff=True, emergency=True))
    firmware.keepalive(0.1)
    assert in_emergency(firmware.vehicle) and firmware.sim.crashed
    assert firmware.latest().state & DroneState.EMERGENCY
    firmware.keepalive(2.0)  # "fly" is ignored in emergency
    assert phase(firmware.sim) is VehiclePhase.LANDED
    firmware.send(Ref(emergency=True))
    firmware.send(Ref())
    firmware.keepalive(0.1)
    assert not in_emergency(firmware.vehicle)
    assert firmware.vehicle.counters.emergencies == 1
    assert firmware.vehicle.counters.emergency_resets == 1


def test_pcmd_is_scaled_by_the_limits_and_the_altitude_limit_holds(firmware: Firmware) -> None:
    firmware.take_off()
    firmware.pcmd = pcmd_from_command(Command(forward=0.4, yaw_ccw=0.2))
    firmware.keepalive(0.1)
    assert same(firmware.sim.stick, Command(forward=0.4, yaw_ccw=0.2))
    firmware.configure(config("control:euler_angle_max", 0.1047),
                       config("control:control_vz_max", 350.0),
                       config("control:control_yaw", 3.49))
    assert same(firmware.sim.stick, Command(forward=0.2, yaw_ccw=0.4), 1e-5)
    firmware.pcmd = pcmd_from_command(Command(up=0.5))
    firmware.keepalive(0.1)
    assert same(firmware.sim.stick, Command(up=0.25), 1e-5)
    firmware.configure(config("control:altitude_max", 1400))
    firmware.keepalive(3.0)  # climbing at a quarter of full speed: stopped at 1.4 m
    # ... plus what the dead time and lag of eq. (1)'s altitude plant carry it on.
    assert 1.4 <= firmware.sim.pose.z_m <= 1.4 + 0.18 * (0.1 + 0.23) + 0.01
    assert firmware.sim.stick.up == 0.0
    before = firmware.vehicle.limits
    firmware.configure(config("control:euler_angle_max", 0.9), config("control:outdoor", "yes"))
    assert firmware.vehicle.limits == before
    counters = firmware.vehicle.counters
    assert counters.configs_refused == 2 and counters.configs_applied == 2 + 4


def test_a_silent_client_holds_2_s_then_hover_then_landing(firmware: Firmware) -> None:
    """R5: 0.5 s without commands changes nothing; 2 s is the link loss."""
    firmware.take_off()
    forward = Command(forward=0.1)
    firmware.pcmd = pcmd_from_command(forward)
    firmware.keepalive(1.0)
    firmware.silent(0.5)
    assert firmware.latest().state & DroneState.COM_WATCHDOG
    assert same(firmware.sim.stick, forward) and not com_lost(firmware.vehicle)
    firmware.keepalive(0.5)
    assert not firmware.latest().state & DroneState.COM_WATCHDOG
    cut_s = firmware.sim.time_s
    firmware.silent(1.95)
    assert same(firmware.sim.stick, forward)  # the last PCMD is held
    assert phase(firmware.sim) is VehiclePhase.FLYING
    firmware.silent(0.1)
    assert com_lost(firmware.vehicle) and firmware.sim.stick == HOVER
    last = firmware.latest()
    assert last.state & DroneState.COM_LOST or firmware.navdata[-1][0] < cut_s + 2.0
    navdata_before = len(firmware.navdata)
    firmware.silent(0.9)
    assert phase(firmware.sim) is VehiclePhase.FLYING  # hovering
    assert len(firmware.navdata) == navdata_before  # the stream stopped with the link
    firmware.silent(0.2)
    assert phase(firmware.sim) is VehiclePhase.LANDING
    firmware.silent(5.0)
    assert phase(firmware.sim) is VehiclePhase.LANDED and not firmware.sim.crashed
    counters = firmware.vehicle.counters
    assert counters.com_lost == 1 and counters.com_lost_landings == 1


def test_com_watchdog_config_sets_the_link_loss_time(firmware: Firmware) -> None:
    firmware.take_off()
    firmware.configure(config("general:com_watchdog", 3))
    firmware.silent(2.5)
    assert not com_lost(firmware.vehicle)
    firmware.silent(0.6)
    assert com_lost(firmware.vehicle)


def test_after_a_link_loss_a_client_starts_again_from_bootstrap(firmware: Firmware) -> None:
    firmware.take_off()
    firmware.silent(2.2)
    assert com_lost(firmware.vehicle)
    firmware.vehicle.receive_wake_up(CLIENT)
    firmware.writer.restart()  # a new session numbers from 1
    firmware.keepalive(0.3)
    again = firmware.latest()
    assert again.state & DroneState.NAVDATA_BOOTSTRAP and again.sequence <= 5
    assert not com_lost(firmware.vehicle)
    assert firmware.vehicle.counters.com_regained == 1


def test_the_sequence_rules_of_the_firmware(firmware: Firmware) -> None:
    parser = firmware.vehicle.parser
    firmware.vehicle.receive_at(b"AT*REF=0,0\r")  # npm ar-drone starts at 0
    firmware.vehicle.receive_at(b"AT*REF=7,0\rAT*REF=5,512\rAT*REF=7,512\r")
    assert phase(firmware.sim) is VehiclePhase.LANDED  # the take-off requests were stale
    assert parser.counters.stale_sequence == 2
    firmware.vehicle.receive_at(b"AT*REF=1,512\r")  # 1 always restarts the count
    assert phase(firmware.sim) is VehiclePhase.TAKING_OFF
    assert parser.counters.accepted == 3


def test_a_nan_pcmd_is_dropped_and_counted(firmware: Firmware) -> None:
    firmware.take_off()
    nan_bits = 2143289344  # float32 NaN as the int32 AT carries
    firmware.vehicle.receive_at(f"AT*PCMD=1,1,{nan_bits},0,0,0\r".encode())
    assert firmware.vehicle.parser.counters.non_finite == 1
    assert all(math.isfinite(v) for v in (firmware.sim.stick.forward, firmware.sim.stick.left))


def test_the_command_line_options(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    ardrone_endpoint.add_arguments(parser.add_argument_group("ardrone"))
    args = parser.parse_args([])
    assert (args.ardrone_port_base, args.ardrone_bind) == (5550, "127.0.0.1")
    assert parser.parse_args(["--ardrone-port-base", "0"]).ardrone_port_base == 0
    with pytest.raises(SystemExit):
        parser.parse_args(["--ardrone-port-base", "65534"])  # 65540 is no port
    assert scenario_file(tmp_path) == FIG14
