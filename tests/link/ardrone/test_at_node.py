"""Independent peer: the npm ar-drone client's AT commands. Its PCMD aliases (front, left, up,
clockwise) give the same bytes as our sign mapping, and everything it sends, numbered from 0
and with REF's base bits left out, parses as meant."""

from __future__ import annotations

import random

from groundstation.link.ardrone.at import (
    Calib,
    Config,
    ControlMode,
    Ctrl,
    Ftrim,
    Pcmd,
    Ref,
    command_from_pcmd,
    encode_command,
    float_to_int32,
    int32_to_float,
    pcmd_from_command,
)
from groundstation.types import Command
from sim_bridge.ardrone.at_parser import AtParser
from tests.link.ardrone.node_peer import run_node


def _nonzero(rng: random.Random) -> float:
    # node negates an exact 0 into -0.0 (sent as -2147483648); we send 0. Keep zeros out.
    return rng.choice([-1, 1]) * rng.uniform(1e-3, 1.0)


def test_node_pcmd_aliases_match_our_sign_mapping() -> None:
    rng = random.Random(17)
    moves = [(_nonzero(rng), _nonzero(rng), _nonzero(rng), _nonzero(rng)) for _ in range(300)]
    calls = [["pcmd", {"front": f, "left": left, "up": u, "clockwise": c}]
             for f, left, u, c in moves]
    theirs = run_node("at.js", stdin=calls)
    for sequence, ((f, left, u, c), line) in enumerate(zip(moves, theirs, strict=True)):
        ours = pcmd_from_command(Command(forward=f, left=left, up=u, yaw_ccw=-c))
        assert encode_command(ours, sequence).decode() == line


def test_everything_node_sends_parses_as_meant() -> None:
    calls = [
        ["ref", {"fly": True}],
        ["pcmd", {"front": 0.5, "clockwise": 0.25}],
        ["ref", {"fly": True, "emergency": True}],
        ["ref", {}],
        ["config", "general:navdata_demo", "TRUE"],
        ["ctrl", 5, 0],
        ["ftrim"],
        ["calibrate", 0],
        ["pcmd", {}],
    ]
    lines = run_node("at.js", stdin=calls)
    assert lines[0] == "AT*REF=0,512\r"  # from 0, without the base bits
    parser = AtParser()
    received = parser.feed("".join(lines).encode())
    assert [r.sequence for r in received] == list(range(len(calls)))
    front = int32_to_float(float_to_int32(0.5))
    quarter = int32_to_float(float_to_int32(0.25))
    assert [r.command for r in received] == [
        Ref(takeoff=True),
        Pcmd(1, 0.0, -front, 0.0, quarter),
        Ref(takeoff=True, emergency=True),
        Ref(),
        Config("general:navdata_demo", "TRUE"),
        Ctrl(ControlMode.ACK),
        Ftrim(),
        Calib(0),
        Pcmd(),
    ]
    pcmd = received[1].command
    assert isinstance(pcmd, Pcmd)
    assert command_from_pcmd(pcmd) == Command(forward=0.5, yaw_ccw=-0.25)
