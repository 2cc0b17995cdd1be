"""Emulator speed: lockstep speed-up for a 60 s mission, and the bottom camera's cost per frame.

Prints, from one run:
- the lockstep speed-up (simulated seconds per wall second, i.e. the ratio against real
  time) of a 60 s mission on configs/fig14_room.toml: take-off, then a ground-station-like
  script that sends a stick command at 15 Hz (a proportional pull towards the goal, on the
  truth) and heartbeats at 1 Hz. Four ways:
    core          the SimDrone alone (physics at 200 Hz, truth, failsafes), no telemetry;
    mavlink       plus the MAVLink vehicle in process (every default stream encoded);
    camera 15 Hz  plus a bottom-camera frame rendered and JPEG-encoded at 15 Hz (what the
                  ground station's 15 Hz loop consumes);
    camera 30 Hz  the same at the camera's served rate;
- the cost of one camera frame: render only, render + JPEG, and render + every effect
  (noise, blur, exposure) + JPEG, in ms and as a ratio against the 33.3 ms frame period at
  30 Hz (the budget a real-time camera has), beside the baseline of a plain JPEG encode of
  the same frame.

Usage: python bench/bench_sim.py [--repeats R]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import median_s, timed, versus
from groundstation.config import build
from groundstation.scenario import Scenario, load_scenario
from groundstation.types import Command, Pose
from sim_bridge.camera import BottomCamera, encode_jpeg
from sim_bridge.clock import LockstepClock
from sim_bridge.config import CameraParams, SimConfig, sim_config_from_scenario
from sim_bridge.drone import SimDrone
from sim_bridge.mavlink.firmware import MavlinkVehicle
from sim_bridge.runner import Runner

SCENARIO = Path(__file__).resolve().parent.parent / "configs" / "fig14_room.toml"
MISSION_S = 60.0
TICK_S = 1 / 15


def _mission(
    scenario: Scenario, config: SimConfig, *, mavlink_on: bool, camera_hz: float | None
) -> tuple[float, int, int]:
    """Fly the scripted mission; (wall seconds, datagrams sent, frames encoded)."""
    sim = SimDrone(scenario, config, seed=1, camera=camera_hz is not None)
    runner = Runner(sim)
    clock = LockstepClock()
    runner.use_lockstep(clock)
    sent = [0]
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    vehicle = None
    if mavlink_on:
        vehicle = MavlinkVehicle(
            sim,
            send=lambda b, a: sent.__setitem__(0, sent[0] + 1),
            now=runner.sync,
            gcs=("127.0.0.1", 14550),
        )
        runner.add(vehicle)
    goal_x, goal_y = scenario.mission.goal

    def fly() -> int:
        """The mission from take-off; the frames encoded."""
        frames = 0
        next_frame_s = 0.0
        sim.arm()
        sim.takeoff()
        k = 0
        while clock.now_s() < MISSION_S - 1e-9:
            if k % 15 == 0:
                if vehicle is not None:
                    heartbeat = gcs.heartbeat_encode(6, 8, 0, 0, 0)
                    vehicle.receive_datagram(bytes(heartbeat.pack(gcs)), ("127.0.0.1", 14550))
                else:
                    sim.note_gcs_heartbeat()
            p = sim.pose
            # A pull towards the goal in the body frame, saturated, like a position loop would.
            dx, dy = goal_x - p.x_m, goal_y - p.y_m
            c, s = math.cos(p.yaw_rad), math.sin(p.yaw_rad)
            fwd = max(-0.1, min(0.1, 0.2 * (c * dx + s * dy)))
            left = max(-0.1, min(0.1, 0.2 * (-s * dx + c * dy)))
            if vehicle is not None:
                stick = gcs.manual_control_encode(1, round(fwd * 1000), round(-left * 1000),
                                                  0, 0, 0)
                vehicle.receive_datagram(bytes(stick.pack(gcs)), ("127.0.0.1", 14550))
            else:
                sim.set_stick(Command(forward=fwd, left=left))
            k += 1
            t_next = min(MISSION_S, k * TICK_S)
            if camera_hz is not None:
                while next_frame_s <= t_next + 1e-9:
                    clock.advance_to(max(clock.now_s(), next_frame_s))
                    frame = sim.capture_frame()
                    if frame is not None:
                        encode_jpeg(frame.image, config.camera.jpeg_quality)
                        frames += 1
                    next_frame_s += 1 / camera_hz
            clock.advance_to(max(clock.now_s(), t_next))
        return frames

    frames, wall_s = timed(fly)
    return wall_s, sent[0], frames


def _frame_costs(repeats: int) -> dict[str, float]:
    """Median seconds per frame of each camera pipeline, over `repeats` x 100 frames."""
    rng = np.random.default_rng(0)
    clean = BottomCamera(CameraParams(), rng)
    effects = build(
        CameraParams,
        {"noise": {"enabled": True}, "blur": {"enabled": True}, "exposure": {"enabled": True}},
        source="bench",
        where="sim.camera",
    )
    noisy = BottomCamera(effects, rng)
    poses = [Pose(0.3 + 0.029 * i, 0.4 + 0.023 * i, 1.2, 0.05, -0.04, 0.07 * i) for i in range(100)]
    sample = clean.capture(0.0, poses[0])
    assert sample is not None

    def per_frame_s(work: Callable[[int, Pose], None]) -> float:
        def every_pose() -> None:
            for i, pose in enumerate(poses):
                work(i, pose)

        return median_s(every_pose, repeats) / len(poses)

    def render(i: int, pose: Pose) -> None:
        frame = clean.capture(i / 30, pose)
        assert frame is not None
        _ = frame.image  # a frame is rendered when its image is first read

    def render_jpeg(i: int, pose: Pose) -> None:
        frame = clean.capture(i / 30, pose)
        assert frame is not None
        encode_jpeg(frame.image, 85)

    def effects_jpeg(i: int, pose: Pose) -> None:
        frame = noisy.capture(i / 30, pose)
        assert frame is not None
        encode_jpeg(frame.image, 85)

    def jpeg_only(i: int, pose: Pose) -> None:
        encode_jpeg(sample.image, 85)

    return {
        "JPEG encode only (baseline)": per_frame_s(jpeg_only),
        "render": per_frame_s(render),
        "render + JPEG": per_frame_s(render_jpeg),
        "render + noise, blur, exposure + JPEG": per_frame_s(effects_jpeg),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    scenario = load_scenario(SCENARIO)
    config = sim_config_from_scenario(scenario)
    print(
        f"lockstep mission: {MISSION_S:.0f} s simulated on {SCENARIO.name}, "
        f"physics {config.physics_rate_hz:.0f} Hz, median of {args.repeats}"
    )
    variants = (
        ("core", False, None),
        ("mavlink", True, None),
        ("mavlink + camera 15 Hz", True, 15.0),
        ("mavlink + camera 30 Hz", True, 30.0),
    )
    for name, mav_on, camera_hz in variants:
        results = [
            _mission(scenario, config, mavlink_on=mav_on, camera_hz=camera_hz)
            for _ in range(args.repeats)
        ]
        wall = statistics.median(r[0] for r in results)
        _, datagrams, frames = results[0]
        print(
            f"  {name:<24} {wall:6.3f} s wall   {MISSION_S / wall:7.1f} x real time   "
            f"({datagrams} datagrams, {frames} frames)"
        )
    print(
        "camera frame, 320 x 240 grey, median time per frame (ratio against the 33.3 ms "
        "frame period at 30 Hz)"
    )
    for name, seconds in _frame_costs(args.repeats).items():
        print("  " + versus(name, seconds, "the frame period", 1 / 30, width=40))


if __name__ == "__main__":
    main()
