"""`groundstation experiment`: fly an identification experiment and write its excitation log.

    groundstation experiment [--scenario FILE] [--link URI] [--fast] [--axes x,y,altitude,yaw]
                             [--amplitude AXIS=A] [--duration-s S] [--out DIR]
                             [--config FILE] [--seed N]

The flight is `groundstation fly`'s (the same link, runtime, flight core and safety rules,
the same flight log in `--out DIR`), its mission an `Experiment` (flight/experiment.py) in
place of the planned path: take off, hold the point of the room with the most room around it
(identification/experiment.py), then per axis steps and a PRBS on top of a gentle hold loop
(`HOLD_GAINS`: weak enough to leave the plant's own response in the data), land. Each
amplitude is the one asked for (default `AMPLITUDES`), lowered when its drift would not fit
the room left around the hold point. The model-mismatch rule is off (the model is what is
being measured); every other rule holds and an abort lands as in any flight. Then the
excitation log `excitation.jsonl` is cut from the flight log (`groundstation identify
DIR/excitation.jsonl`), and drawn in `excitation.png`. Exit 0 when every axis was flown, 1
when the flight ended before (the log then holds the axes flown whole), 2 for bad input, 3
when the flight's record is incomplete (as for fly).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, cast

from groundstation.control.plant import AXES, Axis

if TYPE_CHECKING:
    from groundstation.runtime.setup import FlightSetup

AMPLITUDES: dict[Axis, float] = {"x": 0.06, "y": 0.06, "altitude": 0.3, "yaw": 0.2}
DURATIONS_S: dict[Axis, float] = {"x": 40.0, "y": 40.0, "altitude": 30.0, "yaw": 20.0}
# The hold loop while an axis is excited: (P, T_d) of eq. (8)'s form, a fraction of the
# paper's, so the excitation, not the loop, drives the plant.
HOLD_GAINS: dict[Axis, tuple[float, float]] = {"x": (0.12, 0.42), "y": (0.12, 0.42),
                                               "altitude": (0.5, 0.0), "yaw": (0.3, 0.0)}
BODY_MARGIN_M = 0.1  # kept free around the drone's body while it drifts
EXCITATION_NAME = "excitation.jsonl"
FIGURE_NAME = "excitation.png"  # the commands and the outputs, per axis
MISSION_ROOM_S = 60.0  # of the mission's time: take-off, climb, settling, landing


def axes_list(text: str) -> tuple[Axis, ...]:
    names = tuple(a.strip() for a in text.split(","))
    if not names or any(a not in AXES for a in names) or len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"expected distinct axes of {', '.join(AXES)} "
                                         f"separated by commas, got {text!r}")
    return cast(tuple[Axis, ...], names)  # each checked against AXES above


def amplitude(text: str) -> tuple[Axis, float]:
    axis, _, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if axis not in AXES or not 0 < number <= 1:
        raise argparse.ArgumentTypeError(f"expected AXIS=A with AXIS one of {', '.join(AXES)} "
                                         f"and A in (0, 1], got {text!r}")
    return axis, number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", type=Path, metavar="FILE",
                        help="the room (default configs/fig14_room.toml, as for fly)")
    parser.add_argument("--link", metavar="URI", help="drone link, as for fly (default sim://)")
    parser.add_argument("--fast", action="store_true",
                        help="fly the in-process emulator in lockstep, faster than real time")
    parser.add_argument("--axes", type=axes_list, default=AXES, metavar="x,y,altitude,yaw",
                        help="the axes to excite, in order (default all four)")
    parser.add_argument("--amplitude", type=amplitude, action="append", default=[],
                        metavar="AXIS=A", help="peak excitation of AXIS, a normalized command "
                        "(default x, y 0.06, altitude 0.3, yaw 0.2; lowered to fit the room); "
                        "repeatable")
    parser.add_argument("--duration-s", type=float, metavar="S",
                        help="excitation per axis [s] (default x, y 40, altitude 30, yaw 20)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="folder for the flight log and excitation.jsonl (default: a "
                        "fresh folder under [runtime.log] directory)")
    parser.add_argument("--config", type=Path, metavar="FILE",
                        help="a TOML file whose tables replace the built-in defaults")
    parser.add_argument("--seed", type=int, metavar="N",
                        help="the emulator's random seed (default: the scenario's [sim] seed)")


def run(args: argparse.Namespace) -> int:
    # Imported here: `groundstation --help` stays light.
    import asyncio

    from groundstation.commands.fly import (
        EXIT_LOG_INCOMPLETE,
        StatusLine,
        fly_and_record,
        fresh_folder,
        link_uri,
        scenario_path,
    )
    from groundstation.errors import InputError
    from groundstation.flight.experiment import AxisSignal, Experiment
    from groundstation.identification.experiment import (
        axis_signal,
        excitation_log,
        hold_point,
        safe_amplitude,
    )
    from groundstation.runtime.flight_log import read_flight_log
    from groundstation.runtime.setup import load_setup

    uri = link_uri(args.link, fast=args.fast, seed=args.seed)
    if args.duration_s is not None and not args.duration_s > 0:
        raise InputError(f"--duration-s must be positive, got {args.duration_s:g}")
    setup = load_setup(scenario_path(args.scenario), args.config)
    (hold_x, hold_y), clearance_m = hold_point(setup.scenario)
    room_m = clearance_m - setup.control.follower.body_radius_m - BODY_MARGIN_M
    if room_m <= 0:
        raise InputError(f"{setup.scenario.source}: no point of the room has "
                         f"{setup.control.follower.body_radius_m + BODY_MARGIN_M:g} m free "
                         "around it to fly the experiment in")
    period_s = setup.control.loop_period_s
    durations_s = {axis: args.duration_s or DURATIONS_S[axis] for axis in args.axes}
    timeout_s = setup.runtime.mission.mission_timeout_s
    if sum(durations_s.values()) > timeout_s - MISSION_ROOM_S:
        raise InputError(f"the experiment takes {sum(durations_s.values()):.0f} s, more than "
                         f"the mission's {timeout_s:g} s ([runtime.mission] "
                         f"mission_timeout_s) less {MISSION_ROOM_S:g} s to climb, settle and "
                         "land: fewer axes or a shorter --duration-s")
    asked = {**AMPLITUDES, **dict(args.amplitude)}
    signals = []
    for number, axis in enumerate(args.axes):
        limit = safe_amplitude(axis, setup.plant.axis(axis), room_m)
        if asked[axis] > limit:
            print(f"groundstation experiment: {axis}: amplitude {asked[axis]:g} lowered to "
                  f"{limit:.3g} to stay {room_m:.2f} m within the room", file=sys.stderr)
        signals.append(AxisSignal(axis, axis_signal(min(asked[axis], limit), durations_s[axis],
                                                    period_s, seed=number + 1)))
    experiment = Experiment((hold_x, hold_y), tuple(signals), period_s)
    setup = for_the_experiment(setup, (hold_x, hold_y))
    out = args.out if args.out is not None else fresh_folder(setup)
    summary, lost = asyncio.run(fly_and_record(
        setup, uri, out, bus=None, fast=args.fast, seed=args.seed,
        status=StatusLine(sys.stderr), experiment=experiment))
    logged = excitation_log(read_flight_log(out / "flight.jsonl"), out / EXCITATION_NAME,
                            period_s)
    whole = [a.axis for a in logged if a.complete]
    print(f"held ({hold_x:.2f}, {hold_y:.2f}), {clearance_m:.2f} m from the nearest wall or "
          f"box; {experiment.duration_s:.0f} s of excitation on {', '.join(args.axes)}")
    print(f"outcome: {summary['outcome']}, collisions: {summary['collisions']}")
    print(f"wrote {out / EXCITATION_NAME}: "
          + (", ".join(f"{a.axis} {a.samples} samples{'' if a.complete else ' (cut short)'}"
                       for a in logged) or "no axis"))
    if logged:
        _draw(out)
    if lost:
        print(f"groundstation experiment: warning: the flight's record is incomplete: "
              f"{'; '.join(lost)}", file=sys.stderr)
        return EXIT_LOG_INCOMPLETE
    return 0 if summary["outcome"] == "experiment_done" and len(whole) == len(args.axes) else 1


def _draw(out: Path) -> None:
    """DIR/excitation.png from the log just written; a figure that cannot be written is a
    warning (the log is what matters)."""
    from groundstation.errors import InputError
    from groundstation.identification.log import read_excitation_log
    from groundstation.plots.excitation import draw_excitation

    try:
        draw_excitation(out / FIGURE_NAME, read_excitation_log(out / EXCITATION_NAME))
    except InputError as exc:
        print(f"groundstation experiment: warning: no figure: {exc}", file=sys.stderr)
        return
    print(f"wrote {out / FIGURE_NAME}")


def for_the_experiment(setup: FlightSetup, hold: tuple[float, float]) -> FlightSetup:
    """Start (and hold) at `hold`, the gentle hold loop, no model-mismatch rule."""
    control = setup.control
    gentle = {f"pd_{axis}": replace(getattr(control, f"pd_{axis}"), gain=p, derivative_time_s=d)
              for axis, (p, d) in HOLD_GAINS.items()}
    runtime = setup.runtime
    scenario = setup.scenario
    return replace(setup, scenario=replace(scenario, mission=replace(scenario.mission,
                                                                     start=hold)),
                   control=replace(control, **gentle),
                   runtime=replace(runtime, safety=replace(runtime.safety, model_check=False)))
