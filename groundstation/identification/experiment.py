"""The identification experiment's design and its log: where to hold, what to fly per axis
and how hard, and the excitation log cut from the flight log afterwards.

- `hold_point`: the point of the room with the most room around it (walls and every box of
  the scenario, known or not: the file describes the room), the centre's the first among
  equals;
- `axis_signal`: steps (two cycles of 0, +a, 0, -a, `STEP_HOLD_S` each: gain and time
  constant at a glance) then a PRBS (`PRBS_HOLD_SAMPLES` ticks a bit: the band up to about
  2 Hz at 15 Hz) for the rest of the axis's `duration_s`;
- `safe_amplitude`: the largest step amplitude whose drift stays within the room left: a
  step of a for T moves a velocity plant K / (tau s + 1) by exactly K a T in all (its coast
  included), and the staircase's next steps (0, then -a) bring it back; the integrating
  altitude climbs K a T as well. The hold loop only lessens either;
- `excitation_log`: the ticks between each axis's `excitation` events of the flight log
  (flight/experiment.py), as `groundstation identify` reads them (identification/log.py).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.control.plant import Axis, AxisPlant
from groundstation.errors import InputError
from groundstation.identification.excitation import prbs, steps
from groundstation.identification.log import ExcitationLogWriter
from groundstation.scenario import Scenario

STEP_HOLD_S = 1.0
STEP_CYCLES = 2
PRBS_HOLD_SAMPLES = 3
ALTITUDE_ROOM_M = 0.3  # the height an altitude step may take the drone from its hold
# The whole command of each axis in a tick record's `command`, and the telemetry it moves.
COMMAND_INDEX: dict[Axis, int] = {"x": 0, "y": 1, "altitude": 2, "yaw": 3}
OUTPUT_KEY: dict[Axis, str] = {"x": "vx_body_mps", "y": "vy_body_mps",
                               "altitude": "altitude_m", "yaw": "yaw_rad"}


def hold_point(scenario: Scenario, grid_m: float = 0.05) -> tuple[tuple[float, float], float]:
    """The hold point and its clearance [m] to the nearest wall or box."""
    room = scenario.room
    xs = np.arange(room.x_min_m + grid_m, room.x_max_m, grid_m)
    ys = np.arange(room.y_min_m + grid_m, room.y_max_m, grid_m)
    x, y = np.meshgrid(xs, ys)
    clearance = np.minimum.reduce([x - room.x_min_m, room.x_max_m - x, y - room.y_min_m,
                                   room.y_max_m - y])
    for box in scenario.obstacles:
        dx = np.maximum(np.maximum(box.x_m - x, x - (box.x_m + box.width_m)), 0.0)
        dy = np.maximum(np.maximum(box.y_m - y, y - (box.y_m + box.depth_m)), 0.0)
        clearance = np.minimum(clearance, np.hypot(dx, dy))
    centre = ((room.x_min_m + room.x_max_m) / 2, (room.y_min_m + room.y_max_m) / 2)
    # Most room first, then nearest the centre (a grid's ties are many in an empty room).
    score = np.round(clearance / grid_m) * 1e3 - np.hypot(x - centre[0], y - centre[1])
    best = np.unravel_index(int(np.argmax(score)), score.shape)
    return (float(x[best]), float(y[best])), float(clearance[best])


def safe_amplitude(axis: Axis, plant: AxisPlant, room_m: float) -> float:
    """The largest step amplitude whose drift stays within `room_m` (see the module)."""
    if axis == "yaw":
        return 1.0  # a turn on the spot: no room needed
    room = ALTITUDE_ROOM_M if axis == "altitude" else max(room_m, 0.0)
    return room / (plant.gain * STEP_HOLD_S)


def axis_signal(amplitude: float, duration_s: float, period_s: float, seed: int
                ) -> tuple[float, ...]:
    """Steps, then a PRBS, of peak `amplitude`, `duration_s` long at `period_s`."""
    hold = max(1, round(STEP_HOLD_S / period_s))
    step_samples = 4 * hold * STEP_CYCLES
    total = round(duration_s / period_s)
    if total <= step_samples:
        raise InputError(f"--duration-s {duration_s:g}: at least "
                         f"{(step_samples + 1) * period_s:g} s (the steps take "
                         f"{step_samples * period_s:g} s)")
    signal = np.concatenate([steps(step_samples, hold, amplitude),
                             prbs(total - step_samples, PRBS_HOLD_SAMPLES, amplitude, seed)])
    return tuple(float(v) for v in signal)


@dataclass(frozen=True)
class LoggedAxis:
    axis: Axis
    samples: int
    complete: bool  # its end event came (an abort cuts it short)


def excitation_log(records: Iterable[Mapping[str, Any]], path: Path, period_s: float
                   ) -> list[LoggedAxis]:
    """Write the excitation log of the flight's excited axes to `path`; what it holds."""
    axis: Axis | None = None
    rows: dict[Axis, list[tuple[float, float, float]]] = {}
    complete: set[Axis] = set()
    for record in records:
        kind = record.get("kind")
        if kind == "event" and record.get("event") == "excitation":
            details = record["details"]
            if details["end"]:
                complete.add(details["axis"])
                axis = None
            else:
                axis = details["axis"]
                rows[details["axis"]] = []
        elif kind == "tick" and axis is not None:
            command, telemetry = record.get("command"), record.get("telemetry")
            if command is None or telemetry is None:
                continue
            output = telemetry[OUTPUT_KEY[axis]]
            if math.isfinite(output):
                rows[axis].append((record["t_s"], command[COMMAND_INDEX[axis]], output))
    with ExcitationLogWriter(path, dict.fromkeys(rows, period_s)) as log:
        for logged, samples in rows.items():
            for t_s, command_value, output in samples:
                log.sample(t_s, logged, command_value, output)
    return [LoggedAxis(a, len(r), a in complete) for a, r in rows.items()]
