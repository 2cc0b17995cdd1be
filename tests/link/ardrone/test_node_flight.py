"""Independent peer: the npm `ar-drone` client flies the emulator through its own API.

It takes off, moves forward, lands; every demo navdata packet it decoded (battery,
altitude, velocities, flying state), stamped with the drone's clock from the time option,
is checked against the SimDrone's true state at that very physics step.
"""

from __future__ import annotations

import asyncio
import json
import shutil
from typing import Any

import pytest

from sim_bridge.drone import VehiclePhase as Phase
from tests.link.ardrone.node_peer import AR_DRONE_DIR, NODE_DIR
from tests.sim_bridge.ardrone_emulator import TruthRecord, running_emulator

pytestmark = pytest.mark.realtime

FORWARD = 0.05
CONTROL_STATES = {
    Phase.LANDED: {"CTRL_LANDED"},
    Phase.TAKING_OFF: {"CTRL_TRANS_TAKEOFF"},
    Phase.FLYING: {"CTRL_FLYING", "CTRL_HOVERING"},
    Phase.LANDING: {"CTRL_TRANS_LANDING"},
}


async def fly_node(at_port: int, navdata_port: int) -> dict[str, Any]:
    """fly.js in its own process, while this event loop keeps the emulator running."""
    node = shutil.which("node")
    if node is None or not AR_DRONE_DIR.is_dir():
        pytest.fail(f"the npm ar-drone peer needs node and `npm ci --prefix {NODE_DIR}`")
    process = await asyncio.create_subprocess_exec(
        node, "--no-deprecation", str(NODE_DIR / "fly.js"), str(at_port), str(navdata_port),
        str(FORWARD), stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE)
    out, err = await asyncio.wait_for(process.communicate(), timeout=60.0)
    assert process.returncode == 0, err.decode()
    result: dict[str, Any] = json.loads(out)
    return result


def check(sample: dict[str, Any], truth: TruthRecord, next_phase: Phase) -> None:
    """`truth` is the state after the sample's physics step; a take-off or land command that
    arrived between that step and the packet changed the phase already (`next_phase`, the
    phase after the following step), as it does on the drone."""
    velocity = sample["velocity"]  # mm/s in the drone's frame: x forward, y right, z down
    assert sample["altitudeMeters"] == pytest.approx(truth.z_m, abs=0.0006)
    assert velocity["x"] == pytest.approx(truth.v_forward_mps * 1000, abs=0.01)
    assert velocity["y"] == pytest.approx(-truth.v_left_mps * 1000, abs=0.01)
    assert velocity["z"] == pytest.approx(-truth.vz_mps * 1000, abs=0.01)
    assert sample["batteryPercentage"] == round(truth.battery_pct)
    assert sample["flying"] == (1 if truth.phase is not Phase.LANDED else 0)
    assert sample["controlState"] in CONTROL_STATES[truth.phase] | CONTROL_STATES[next_phase]


async def test_the_npm_client_takes_off_moves_and_lands_and_reads_the_truth() -> None:
    async with running_emulator() as emulator:
        at_port, navdata_port, _ = emulator.ports
        result = await fly_node(at_port, navdata_port)
        sim, counters = emulator.sim, emulator.endpoint.counters()
    assert result["error"] is None, result
    assert [e["name"] for e in result["events"]] == ["hovering", "stopped", "landed"]
    samples = result["samples"]
    assert len(samples) > 60
    for sample in samples:
        truth = emulator.truth.at(sample["droneTimeMs"] / 1000.0)
        step = round(truth.t_s / emulator.sim.dt_s)
        check(sample, truth, emulator.truth.records.get(step + 1, truth).phase)
    phases = {emulator.truth.at(s["droneTimeMs"] / 1000.0).phase for s in samples}
    assert phases == set(Phase)  # it saw the whole flight
    assert max(s["velocity"]["x"] for s in samples) > 0.5 * FORWARD * 7270  # it moved
    assert min(s["batteryPercentage"] for s in samples) < 100  # and the battery drained
    assert sim.took_off and sim.phase is Phase.LANDED and not sim.crashed
    assert counters["takeoffs"] == 1 and counters["landings"] == 1
    assert counters["at_malformed"] == 0 and counters["at_stale_sequence"] == 0
    assert counters["configs_applied"] == 2  # navdata_demo, navdata_options
