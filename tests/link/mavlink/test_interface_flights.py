"""Whole flights of the default room over real UDP in lockstep, against the emulator's
ArduPilot and PX4 personalities (`tests/link/mavlink/lockstep_flight.py`): the goal reached
with no collision on the emulator's truth, the path accuracy the issue-6 goals ask, and no
slower than 1.3 x the manual-stick flight (the generic vehicle) of the same room; and a pilot
taking over mid-flight stops the ground station's commands within one tick. pymavlink's own
`mavflightmodes.py` names the modes in the ground station's .tlog of each flight."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.adapter import MavlinkUdpLink
from groundstation.runtime.flight_loop import TickView
from tests.link.mavlink.autopilots import TICK_S
from tests.link.mavlink.lockstep_flight import UdpEmulator, fly_udp_lockstep
from tests.sim_bridge.test_mavflightmodes import modes_named

pytestmark = pytest.mark.realtime  # three lockstep flights over UDP, ~40 s together

# The modes of each flight as pymavlink names them (boot, take-off, flight, landing).
MODES = {"ardupilot": ["STABILIZE", "GUIDED", "LAND"],
         "px4": ["TAKEOFF", "LOITER", "OFFBOARD", "LAND"]}
FIGURES = ("outcome", "collisions", "true_path_error_rms_m", "true_path_error_max_m",
           "flight_time_s")


def figures(summary: dict[str, Any]) -> str:
    return ", ".join(f"{key} {summary[key]}" for key in FIGURES)


async def test_ardupilot_and_px4_fly_the_room_as_well_as_the_sticks(tmp_path: Path) -> None:
    sticks = (await fly_udp_lockstep(tmp_path, "generic")).summary
    print(f"\ngeneric (MANUAL_CONTROL, signed z): {figures(sticks)}")
    for autopilot in ("ardupilot", "px4"):
        flown = await fly_udp_lockstep(tmp_path, autopilot)
        summary = flown.summary
        ratio = summary["flight_time_s"] / sticks["flight_time_s"]
        print(f"{autopilot} ({flown.link.interface}): {figures(summary)}, "
              f"time / sticks {ratio:.2f}")
        assert flown.link.interface == "setpoint"
        assert (summary["outcome"], summary["collisions"]) == ("reached", 0)
        assert summary["true_path_error_rms_m"] <= 0.05
        assert summary["true_path_error_max_m"] <= 0.15
        assert ratio <= 1.3
        counters = flown.link.counters
        assert counters["handovers"] == 0 and counters["vision_sent"] > 0
        # The tool prints a line per heartbeat after each change (the tlog holds both
        # directions, the ground station's own heartbeats too): its changes are what count.
        named = modes_named(flown.tlog)
        modes = [m for i, m in enumerate(named) if i == 0 or named[i - 1] != m]
        print(f"{autopilot} modes in the ground station's tlog: {modes}")
        assert modes[-len(MODES[autopilot]):] == MODES[autopilot]


@pytest.mark.parametrize(("autopilot", "pilot_mode", "pilot_land"), [
    ("ardupilot", 5, 9),  # LOITER: the pilot's mode switch; then LAND
    ("px4", 3 << 16, 4 << 16 | 6 << 24),  # POSCTL; then AUTO.LAND
])
async def test_a_pilot_taking_over_mid_flight_stops_the_commands_within_one_tick(
        tmp_path: Path, autopilot: str, pilot_mode: int, pilot_land: int) -> None:
    switched: list[float] = []  # when the pilot switched (the emulator's clock)
    noticed: list[tuple[float, int, int]] = []  # each tick after the link saw it: the time,
    # the commands sent so far and the vehicle's mode

    def pilot(view: TickView, emulator: UdpEmulator, link: MavlinkUdpLink) -> None:
        personality = emulator.endpoint.vehicle.personality
        if link.handed_over:
            noticed.append((emulator.clock.now_s(), link.counters["commands_sent"],
                            emulator.endpoint.vehicle.custom_mode))
            if emulator.clock.now_s() - noticed[0][0] >= 3.0:  # the pilot flies it, then lands
                personality.set_mode(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, pilot_land,
                                     emulator.sim.time_s)
        elif not switched and view.snapshot.phase.value == "follow" and view.t_s > 8.0:
            switched.append(emulator.clock.now_s())
            personality.set_mode(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, pilot_mode,
                                 emulator.sim.time_s)

    flown = await fly_udp_lockstep(tmp_path, autopilot, on_tick=pilot)
    assert switched and noticed, "no hand-over seen"
    # Seen at the vehicle's next heartbeat (1 Hz), and from that tick on not one command.
    assert noticed[0][0] - switched[0] <= 1.0 + TICK_S
    assert {sent for _, sent, _ in noticed} == {noticed[0][1]}
    assert {mode for t_s, _, mode in noticed if t_s - noticed[0][0] < 3.0} == {pilot_mode}
    assert len(flown.events("handover")) == 1  # reported, and the log goes on ...
    phases = [e["details"]["phase"] for e in flown.events("phase")]
    assert phases[-2:] == ["handed_over", "landed"]  # ... until the pilot has landed it
    assert flown.summary["outcome"] == "handed_over" and flown.summary["collisions"] == 0
