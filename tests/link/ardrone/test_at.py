"""AT commands: the spec's worked values, the sign mapping, the writer's packing and NaN policy
(the parser's firmware rules: tests/sim_bridge/test_at_parser.py)."""

from __future__ import annotations

import itertools
import math
import struct

import pytest

from groundstation.errors import InputError
from groundstation.link.ardrone.at import (
    AT_MAX_DATAGRAM_CHARS,
    HOVER_PCMD,
    INT32_MAX,
    AtCommand,
    AtWriter,
    Calib,
    Comwdg,
    Config,
    ConfigIds,
    ControlMode,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdFlag,
    PcmdMag,
    Ref,
    command_from_pcmd,
    config,
    encode_command,
    float_to_int32,
    int32_to_float,
    pcmd_from_command,
)
from groundstation.types import HOVER, Command

# Spec §1.2, V1 and V3b.
FLOAT_TABLE = [
    (-0.8, -1085485875),
    (0.5, 1056964608),
    (-0.5, -1090519040),
    (0.25, 1048576000),
    (0.1, 1036831949),
    (-0.1, -1110651699),
    (0.75, 1061158912),
    (-0.75, -1086324736),
    (1.0, 1065353216),
    (-1.0, -1082130432),
    (0.0, 0),
]


@pytest.mark.parametrize(("value", "wire"), FLOAT_TABLE)
def test_float_table_of_the_spec(value: float, wire: int) -> None:
    assert float_to_int32(value) == wire
    assert int32_to_float(wire) == struct.unpack("<f", struct.pack("<f", value))[0]


@pytest.mark.parametrize(
    ("command", "sequence", "wire"),
    [
        (Ref(takeoff=True), 26, b"AT*REF=26,290718208\r"),  # pyardrone issue #16 test
        (Ref(), 4, b"AT*REF=4,290717696\r"),
        (Ref(emergency=True), 7, b"AT*REF=7,290717952\r"),
        (Comwdg(), 100, b"AT*COMWDG=100\r"),  # no trailing comma
        (Pcmd(1, -0.8, 0.5, 0.0, 0.25), 5, b"AT*PCMD=5,1,-1085485875,1056964608,0,1048576000\r"),
        (
            PcmdMag(5, 0.1, -0.1, 0.0, 0.0, 0.5, 0.0),
            6,
            b"AT*PCMD_MAG=6,5,1036831949,-1110651699,0,0,1056964608,0\r",
        ),
        (config("general:navdata_demo", True), 2, b'AT*CONFIG=2,"general:navdata_demo","TRUE"\r'),
        (Ctrl(ControlMode.ACK), 3, b"AT*CTRL=3,5,0\r"),
        (Ftrim(), 9, b"AT*FTRIM=9\r"),
        (Calib(), 10, b"AT*CALIB=10,0\r"),
        (
            ConfigIds("0a1b2c3d", "00000000", "ffffffff"),
            11,
            b'AT*CONFIG_IDS=11,"0a1b2c3d","00000000","ffffffff"\r',
        ),
    ],
)
def test_worked_strings(command: AtCommand, sequence: int, wire: bytes) -> None:
    assert encode_command(command, sequence) == wire


def test_config_value_text() -> None:
    # pyardrone's tests/test_at.py string parameters.
    assert [config("k:v", v).value for v in (True, False, 6543, 0.5)] == [
        "TRUE",
        "FALSE",
        "6543",
        "0.5",
    ]
    assert config("control:euler_angle_max", 0.35).value == "0.35"
    with pytest.raises(InputError, match="not finite"):
        config("control:euler_angle_max", math.nan)


# --- the sign mapping -------------------------------------------------------------------------


def test_node_front_and_clockwise_equal_our_forward_and_negative_yaw_ccw() -> None:
    # V3b: node `pcmd({front: 0.5, clockwise: 0.25})` at seq 3.
    pcmd = pcmd_from_command(Command(forward=0.5, yaw_ccw=-0.25))
    assert encode_command(pcmd, 3) == b"AT*PCMD=3,1,0,-1090519040,0,1048576000\r"


@pytest.mark.parametrize(
    ("command", "roll", "pitch", "gaz", "yaw"),
    [
        (Command(forward=0.5), 0.0, -0.5, 0.0, 0.0),  # nose down = forward
        (Command(forward=-0.5), 0.0, 0.5, 0.0, 0.0),
        (Command(left=0.25), -0.25, 0.0, 0.0, 0.0),  # roll positive = right
        (Command(up=0.75), 0.0, 0.0, 0.75, 0.0),
        (Command(yaw_ccw=0.1), 0.0, 0.0, 0.0, -0.1),  # yaw positive = clockwise
    ],
)
def test_sign_mapping(command: Command, roll: float, pitch: float, gaz: float,
                      yaw: float) -> None:
    pcmd = pcmd_from_command(command)
    assert pcmd == Pcmd(PcmdFlag.PROGRESSIVE, roll, pitch, gaz, yaw)
    assert command_from_pcmd(pcmd) == command
    assert b"-2147483648" not in encode_command(pcmd, 1)  # no -0.0 from a negated zero


def test_hover_is_the_flag_zero_pcmd() -> None:
    assert pcmd_from_command(HOVER) is HOVER_PCMD
    assert pcmd_from_command(Command(-0.0, -0.0, 0.0, -0.0)) is HOVER_PCMD
    assert encode_command(HOVER_PCMD, 12) == b"AT*PCMD=12,0,0,0,0,0\r"
    assert command_from_pcmd(Pcmd(PcmdFlag.HOVER, 0.5, 0.5, 0.5, 0.5)) == HOVER


# --- writer -----------------------------------------------------------------------------------


def test_one_sequence_number_per_command_and_restart() -> None:
    writer = AtWriter()
    assert writer.pack([Ref(), HOVER_PCMD]) == [b"AT*REF=1,290717696\rAT*PCMD=2,0,0,0,0,0\r"]
    assert writer.pack([Comwdg()]) == [b"AT*COMWDG=3\r"]
    writer.restart()
    assert writer.pack([Comwdg()]) == [b"AT*COMWDG=1\r"]
    writer.next_sequence = INT32_MAX
    assert writer.pack([Ftrim(), Ftrim()]) == [f"AT*FTRIM={INT32_MAX}\rAT*FTRIM=1\r".encode()]
    assert (writer.counters.commands, writer.counters.datagrams) == (6, 4)


def test_packing_fills_datagrams_and_never_splits_a_command() -> None:
    writer = AtWriter()
    commands: list[AtCommand] = [
        Pcmd(1, 0.1 * (i % 10) - 0.5, 0.3, -0.2, 0.05) if i % 3 else config("k:v", "x" * (i % 40))
        for i in range(200)
    ]
    datagrams = writer.pack(commands)
    assert len(datagrams) > 1
    assert all(len(d) <= AT_MAX_DATAGRAM_CHARS and d.endswith(b"\r") for d in datagrams)
    pieces = [p for d in datagrams for p in d.split(b"\r") if p]
    assert pieces == [encode_command(c, i + 1).rstrip(b"\r") for i, c in enumerate(commands)]
    # Greedy: the first command of each datagram would not have fit in the one before.
    for before, after in itertools.pairwise(datagrams):
        first = after.split(b"\r")[0] + b"\r"
        assert len(before) + len(first) > AT_MAX_DATAGRAM_CHARS


def test_non_finite_pcmd_becomes_a_counted_hover() -> None:
    writer = AtWriter()
    datagrams = writer.pack([
        Pcmd(1, math.nan, 0.0, 0.0, 0.0),
        PcmdMag(5, 0.0, 0.0, 0.0, 0.0, math.inf, 0.0),
        pcmd_from_command(Command(forward=-math.inf)),
        Pcmd(1, 0.5, 0.0, 0.0, 0.0),
    ])
    assert datagrams == [
        b"AT*PCMD=1,0,0,0,0,0\rAT*PCMD=2,0,0,0,0,0\rAT*PCMD=3,0,0,0,0,0\r"
        b"AT*PCMD=4,1,1056964608,0,0,0\r"
    ]
    assert writer.counters.nan_dropped == 3


def test_out_of_range_pcmd_is_clamped_and_counted() -> None:
    writer = AtWriter()
    assert writer.pack([Pcmd(1, 1.5, -3.0, 1e300, 0.0)]) == [
        b"AT*PCMD=1,1,1065353216,-1082130432,1065353216,0\r"
    ]
    assert writer.counters.clamped == 1


def test_bad_non_motion_arguments_raise_and_send_nothing() -> None:
    writer = AtWriter()
    with pytest.raises(InputError, match="CTRL mode"):
        writer.pack([Ref(), Ctrl(2**40)])
    with pytest.raises(InputError, match="over one datagram"):
        writer.pack([config("k:v", "x" * 1100)])
    assert writer.next_sequence == 1
    assert writer.counters.commands == 0
    with pytest.raises(InputError, match="printable ASCII"):
        Config('video:"bad"', "1")
    with pytest.raises(InputError, match="printable ASCII"):
        Config("k:v", "line\rbreak")
    with pytest.raises(InputError, match="8 hex digits"):
        ConfigIds("1234", "00000000", "00000000")
    with pytest.raises(InputError, match="sequence number"):
        encode_command(Ftrim(), -1)
    with pytest.raises(InputError, match="not a finite float32"):
        float_to_int32(1e39)
