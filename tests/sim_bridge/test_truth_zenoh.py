"""The truth on zenoh, received by a real second session over tcp/127.0.0.1."""

from __future__ import annotations

import json
import time
from typing import Any

import zenoh

from sim_bridge.clock import LockstepClock
from sim_bridge.runner import Runner
from sim_bridge.truth_publisher import TRUTH_SCHEMA, TruthPublisher, open_session
from tests.sim_bridge.conftest import ScenarioWriter
from tests.sim_bridge.helpers import make_drone
from tests.support.ports import free_tcp_port


def _drain(subscriber: Any, wait_s: float) -> list[dict[str, Any]]:
    out = []
    end = time.monotonic() + wait_s
    while time.monotonic() < end:
        sample = subscriber.try_recv()
        if sample is None:
            time.sleep(0.005)
            continue
        out.append(json.loads(sample.payload.to_bytes()))
    return out


def test_truth_and_score_reach_a_second_session(write_scenario: ScenarioWriter) -> None:
    sim = make_drone(write_scenario("[sim]\nvehicle = 'zed'\n"))
    runner = Runner(sim)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    emulator_session = open_session([endpoint], [])
    listener: zenoh.Session = open_session([], [endpoint])
    try:
        truth_sub = listener.declare_subscriber("sim/zed/truth")
        score_sub = listener.declare_subscriber("sim/zed/score")
        publisher = TruthPublisher(sim, emulator_session)
        runner.add(publisher)
        sim.arm()
        sim.takeoff()  # climbing from here on, in lockstep
        received: list[dict[str, Any]] = []
        deadline = time.monotonic() + 10
        while not received and time.monotonic() < deadline:  # until the sessions have met
            clock.advance(0.05)
            received = _drain(truth_sub, 0.02)
        assert received, "no truth sample within 10 s"
        start = clock.now_s()
        clock.advance(1.0)  # 20 more samples at 20 Hz
        batch = _drain(truth_sub, 0.5)
        assert len(batch) >= 20
        assert all(s["schema"] == TRUTH_SCHEMA and s["vehicle"] == "zed" for s in batch)
        times = [s["t_s"] for s in batch]
        assert times == sorted(times) and times[-1] == clock.now_s()
        assert times[-1] - start == 1.0
        last = batch[-1]
        assert last["z_m"] == sim.pose.z_m and last["phase"] == sim.phase.value
        assert last["clearance_m"] > 0 and last["collisions"] == 0
        publisher.publish_score(sim.score())
        scores = _drain(score_sub, 1.0)
        assert len(scores) == 1 and scores[0]["schema"] == "sim_bridge.score/1"
        publisher.close()
    finally:
        listener.close()  # type: ignore[no-untyped-call]
        emulator_session.close()  # type: ignore[no-untyped-call]
