"""An identification experiment flown on the emulator's own physics, in lockstep.

`SimDrone` (its `[sim.plant.*]` the true plant, its sensor noise on) takes off and hovers;
then each axis in turn gets its excitation on top of a gentle hold loop that keeps the
drone near where it started (a weak PD on the true position, heading and height, as the
localization would give them, which feeds none of the measurement noise back into the
command). Sticks go in and the measurements come out as telemetry carries them: the flow's
body velocity, its ground distance, the attitude's heading. The log is the excitation log
`groundstation identify` reads.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from groundstation.control.plant import Axis, PlantParams
from groundstation.identification.excitation import prbs
from groundstation.identification.log import ExcitationLogWriter
from groundstation.scenario import load_scenario
from groundstation.types import Command
from sim_bridge.config import (
    AltitudeNoiseParams,
    AttitudeNoiseParams,
    SimConfig,
    VelocityNoiseParams,
)
from sim_bridge.drone import SimDrone

ROOM = Path(__file__).with_name("data") / "empty_room.toml"
LOOP_PERIOD_S = 1.0 / 15.0
YAW_PERIOD_S = 0.005  # the paper's yaw sampling: its 31 ms lag is under half a 15 Hz sample


@dataclass(frozen=True)
class AxisExperiment:
    """How long, how fast and how hard one axis is excited (PRBS bits of `hold_samples`)."""

    duration_s: float
    sample_period_s: float
    amplitude: float
    hold_samples: int


EXPERIMENTS: dict[Axis, AxisExperiment] = {
    "x": AxisExperiment(40.0, LOOP_PERIOD_S, 0.06, 3),
    "y": AxisExperiment(40.0, LOOP_PERIOD_S, 0.06, 3),
    "altitude": AxisExperiment(40.0, LOOP_PERIOD_S, 0.3, 3),
    "yaw": AxisExperiment(12.0, YAW_PERIOD_S, 0.2, 10),
}
# The hold loop: command per metre (radian) of error and per m/s (rad/s) of rate.
HOLD_P, HOLD_D = {"x": 0.12, "y": 0.12, "altitude": 0.5, "yaw": 0.3}, {"x": 0.05, "y": 0.05}


def emulator(plant: PlantParams, seed: int) -> SimDrone:
    """The emulator's drone in an empty room with `plant` and its sensor noise, hovering at
    the room's centre."""
    config = SimConfig(plant=plant, velocity_noise=VelocityNoiseParams(enabled=True),
                       altitude_noise=AltitudeNoiseParams(enabled=True),
                       attitude_noise=AttitudeNoiseParams(enabled=True))
    drone = SimDrone(load_scenario(ROOM), config, seed=seed,
                     camera=False)
    drone.arm()
    drone.takeoff()
    while drone.phase.value != "flying":
        drone.note_gcs_heartbeat()
        drone.step_to(drone.time_s + LOOP_PERIOD_S)
    return drone


def fly_experiment(path: Path, plant: PlantParams, seed: int = 1,
                   axes: tuple[Axis, ...] = ("x", "y", "altitude", "yaw"),
                   shape: Callable[[Axis, np.ndarray], np.ndarray] | None = None) -> SimDrone:
    """Fly each axis's excitation, write the log to `path`, return the drone (its truth).
    `shape` may change an axis's excitation (to make a bad log)."""
    drone = emulator(plant, seed)
    home = drone.pose
    with ExcitationLogWriter(path, {a: EXPERIMENTS[a].sample_period_s for a in axes}) as log:
        for number, axis in enumerate(axes):
            spec = EXPERIMENTS[axis]
            samples = round(spec.duration_s / spec.sample_period_s)
            excitation = prbs(samples, spec.hold_samples, spec.amplitude, seed + number)
            if shape is not None:
                excitation = shape(axis, excitation)
            start_s = drone.time_s
            for k, extra in enumerate(excitation):
                t_s = start_s + k * spec.sample_period_s
                drone.step_to(t_s)
                hold = _hold(drone, home.x_m, home.y_m, home.z_m, home.yaw_rad)
                command = {**hold, axis: float(np.clip(hold[axis] + extra, -1.0, 1.0))}
                log.sample(t_s, axis, command[axis], _measured(drone, axis))
                drone.set_stick(Command(command["x"], command["y"], command["altitude"],
                                        command["yaw"]))
                drone.note_gcs_heartbeat()
            drone.step_to(drone.time_s + 1.0)
    return drone


def _hold(drone: SimDrone, x_m: float, y_m: float, z_m: float, yaw_rad: float
          ) -> dict[str, float]:
    state, pose = drone.state, drone.pose
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    ex, ey = x_m - pose.x_m, y_m - pose.y_m
    heading_error = math.remainder(yaw_rad - pose.yaw_rad, math.tau)
    return {
        "x": HOLD_P["x"] * (c * ex + s * ey) - HOLD_D["x"] * state.v_forward_mps,
        "y": HOLD_P["y"] * (-s * ex + c * ey) - HOLD_D["y"] * state.v_left_mps,
        "altitude": HOLD_P["altitude"] * (z_m - pose.z_m),
        "yaw": HOLD_P["yaw"] * heading_error,
    }


def _measured(drone: SimDrone, axis: Axis) -> float:
    """What the telemetry says of `axis` now."""
    if axis == "yaw":
        return drone.measure_attitude().yaw_rad
    flow = drone.measure_flow()
    return {"x": flow.v_forward_mps, "y": flow.v_left_mps,
            "altitude": flow.ground_distance_m}[axis]
