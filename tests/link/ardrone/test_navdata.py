"""Navdata: the spec's vectors V4 (node's full-mode fixture) and V5 (a bootstrap packet), the
encoder, the sequence rules, and the CONFIG / ACK handshake."""

from __future__ import annotations

import math
import random
import struct

import pytest

from groundstation.errors import InputError
from groundstation.link.ardrone.at import (
    AtWriter,
    Config,
    ConfigIds,
    ControlMode,
    Ctrl,
    Pcmd,
    Ref,
    config,
    encode_command,
)
from groundstation.link.ardrone.navdata import (
    DEMO_OPTIONS_MASK,
    NAVDATA_MAGIC,
    SEQUENCE_REORDER_WINDOW,
    ConfigHandshake,
    ControlState,
    DemoData,
    DroneState,
    Navdata,
    NavdataDecoder,
    Rejection,
    command_ack_after,
    demo_mode_configs,
    encode_navdata,
    flight_state,
    parse_navdata,
)
from groundstation.types import FlightState
from sim_bridge.ardrone.at_parser import AtParser
from tests.link.ardrone.node_peer import fixture_bytes

V5_BOOTSTRAP = bytes.fromhex("88776655" "100c804f" "01000000" "00000000" "ffff0800" "a6020000")

DEMO = DemoData(
    control_state=ControlState.FLYING,
    control_minor=0,
    battery_pct=87,
    roll_rad=0.05,
    pitch_rad=-0.1,
    yaw_rad=2.5,
    altitude_m=1.234,
    vx_body_mps=0.4,
    vy_body_mps=-0.25,
    vz_mps=0.1,
)
FLYING = DroneState.FLYING | DroneState.NAVDATA_DEMO


def test_v4_full_mode_fixture() -> None:
    packet = fixture_bytes("navdata.bin")
    assert len(packet) == 2120
    navdata = parse_navdata(packet)
    assert isinstance(navdata, Navdata)
    assert navdata.state == 0x4F8000D0
    assert navdata.state & DroneState.COM_WATCHDOG and navdata.state & DroneState.COMMAND_ACK
    assert not navdata.state & (DroneState.FLYING | DroneState.EMERGENCY)
    assert (navdata.sequence, navdata.vision_flag) == (300711, 1)
    assert navdata.option_tags == tuple(range(28))  # tags 0..27, skipped by their size
    demo = navdata.demo
    assert demo is not None
    assert (demo.control_state, demo.control_minor, demo.battery_pct) == (
        ControlState.LANDED, 0, 50)
    assert math.degrees(demo.pitch_rad) == pytest.approx(2.974, abs=1e-9)  # theta, nose up
    assert math.degrees(demo.roll_rad) == pytest.approx(0.55, abs=1e-9)
    assert math.degrees(demo.yaw_rad) == pytest.approx(-1.933, abs=1e-9)  # psi is clockwise
    assert demo.altitude_m == 0.0
    assert demo.vx_body_mps == pytest.approx(0.0585307739675045 / 1000, rel=1e-12)
    assert demo.vy_body_mps == pytest.approx(0.8817979097366333 / 1000, rel=1e-12)  # y right
    assert demo.vz_mps == 0.0
    assert flight_state(navdata) is FlightState.LANDED
    assert struct.unpack_from("<I", packet, 2116)[0] == 46179 == sum(packet[:2112])


def test_v5_bootstrap_packet_decodes_and_is_what_we_encode() -> None:
    navdata = parse_navdata(V5_BOOTSTRAP)
    assert isinstance(navdata, Navdata)
    assert navdata.state == 0x4F800C10
    assert navdata.state & DroneState.NAVDATA_BOOTSTRAP
    assert (navdata.sequence, navdata.vision_flag, navdata.demo, navdata.option_tags) == (
        1, 0, None, ())
    assert encode_navdata(DroneState(0x4F800C10), 1) == V5_BOOTSTRAP


def test_demo_round_trip_through_the_encoder() -> None:
    rng = random.Random(5)
    for sequence in range(1, 200):
        demo = DemoData(
            control_state=rng.choice(list(ControlState)),
            control_minor=rng.randrange(9),
            battery_pct=rng.randint(0, 100),
            roll_rad=rng.uniform(-0.5, 0.5),
            pitch_rad=rng.uniform(-0.5, 0.5),
            yaw_rad=rng.uniform(-math.pi, math.pi),
            altitude_m=round(rng.uniform(0, 3), 3),
            vx_body_mps=rng.uniform(-2, 2),
            vy_body_mps=rng.uniform(-2, 2),
            vz_mps=rng.uniform(-1, 1),
        )
        packet = encode_navdata(FLYING, sequence, demo=demo)
        assert len(packet) == 16 + 148 + 8
        navdata = parse_navdata(packet)
        assert isinstance(navdata, Navdata) and navdata.demo is not None
        assert navdata.option_tags == (0,)
        got = navdata.demo
        assert (got.control_state, got.control_minor, got.battery_pct) == (
            demo.control_state, demo.control_minor, demo.battery_pct)
        assert got.altitude_m == demo.altitude_m
        for name in ("roll_rad", "pitch_rad", "yaw_rad", "vx_body_mps", "vy_body_mps", "vz_mps"):
            # float32 on the wire: about 7 significant digits of mdeg or mm/s
            assert getattr(got, name) == pytest.approx(getattr(demo, name), abs=1e-6), name


def test_encoder_refuses_what_a_drone_could_not_send() -> None:
    with pytest.raises(InputError, match="pitch_rad"):
        encode_navdata(FLYING, 1, demo=DemoData(3, 0, 50, 0.0, math.nan, 0.0, 1.0, 0, 0, 0))
    with pytest.raises(InputError, match="battery"):
        encode_navdata(FLYING, 1, demo=DemoData(3, 0, 101, 0.0, 0.0, 0.0, 1.0, 0, 0, 0))
    with pytest.raises(InputError, match="sequence"):
        encode_navdata(FLYING, 2**32)


@pytest.mark.parametrize(
    ("state", "control", "expected"),
    [
        (DroneState(0), ControlState.LANDED, FlightState.LANDED),
        (DroneState.FLYING, ControlState.TRANS_TAKEOFF, FlightState.TAKING_OFF),
        (DroneState.FLYING, ControlState.HOVERING, FlightState.FLYING),
        (DroneState.FLYING, ControlState.FLYING, FlightState.FLYING),
        (DroneState.FLYING, ControlState.TRANS_LANDING, FlightState.LANDING),
        (DroneState.EMERGENCY, ControlState.LANDED, FlightState.EMERGENCY),
        (DroneState(0), ControlState.TEST, FlightState.UNKNOWN),
    ],
)
def test_flight_state(state: DroneState, control: int, expected: FlightState) -> None:
    demo = DemoData(control, 0, 50, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert flight_state(Navdata(state, 1, 0, demo, (0,))) is expected


# --- sequence rules ---------------------------------------------------------------------------


def test_sequence_rules_and_resync() -> None:
    decoder = NavdataDecoder()

    def accepted(sequence: int, state: DroneState = FLYING) -> bool:
        return decoder.decode(encode_navdata(state, sequence, demo=DEMO)) is not None

    assert accepted(100)
    assert accepted(101)
    assert not accepted(101)  # duplicate
    assert not accepted(90)  # late, reordered
    assert accepted(105)  # gaps are fine
    assert accepted(50, FLYING | DroneState.COM_WATCHDOG)  # the SDK resets on the watchdog bit
    assert accepted(51)
    assert accepted(51 + 5000)
    assert accepted(1)  # far behind: the drone restarted (bootstrap again)
    decoder.resync()  # after a receive timeout
    assert accepted(1)
    assert decoder.counters.stale_sequence == 2
    assert decoder.counters.accepted == 8 == decoder.counters.packets() - 2
    assert SEQUENCE_REORDER_WINDOW <= 5000


def test_a_rejected_packet_does_not_move_the_expectation() -> None:
    decoder = NavdataDecoder()
    assert decoder.decode(encode_navdata(FLYING, 10, demo=DEMO)) is not None
    corrupt = bytearray(encode_navdata(FLYING, 500, demo=DEMO))
    corrupt[-1] ^= 0x40  # checksum
    assert decoder.decode(bytes(corrupt)) is None
    assert decoder.decode(encode_navdata(FLYING, 11, demo=DEMO)) is not None
    assert decoder.counters.bad_checksum == 1


@pytest.mark.parametrize(
    ("packet", "reason"),
    [
        (b"", Rejection.TRUNCATED),
        (b"\x88\x77", Rejection.TRUNCATED),
        (b"\x00\x01", Rejection.BAD_MAGIC),
        (struct.pack("<IIII", 0x12345678, 0, 1, 0) + bytes(8), Rejection.BAD_MAGIC),
        (struct.pack("<IIII", NAVDATA_MAGIC, 0, 1, 0), Rejection.TRUNCATED),
        (struct.pack("<IIIIHH", NAVDATA_MAGIC, 0, 1, 0, 0, 0), Rejection.BAD_OPTION_SIZE),
        (struct.pack("<IIIIHH", NAVDATA_MAGIC, 0, 1, 0, 0, 3), Rejection.BAD_OPTION_SIZE),
        (struct.pack("<IIIIHH", NAVDATA_MAGIC, 0, 1, 0, 5, 400), Rejection.BAD_OPTION_SIZE),
        (bytes(4097), Rejection.TOO_LONG),
    ],
)
def test_rejections(packet: bytes, reason: Rejection) -> None:
    assert parse_navdata(packet) is reason


def test_checksum_option_must_end_the_packet() -> None:
    packet = encode_navdata(FLYING, 3, demo=DEMO)
    assert parse_navdata(packet + b"\x00") is Rejection.BAD_OPTION_SIZE
    assert parse_navdata(packet[:-8]) is Rejection.TRUNCATED  # no checksum option at all


# --- the CONFIG / ACK handshake ---------------------------------------------------------------


def test_handshake_one_config_at_a_time() -> None:
    handshake = ConfigHandshake()
    first, second = demo_mode_configs()
    assert (first.key, first.value) == ("general:navdata_demo", "TRUE")
    assert second.value == str(DEMO_OPTIONS_MASK)
    handshake.submit(first, second)
    bootstrap = DroneState.NAVDATA_BOOTSTRAP
    ack = bootstrap | DroneState.COMMAND_ACK
    assert handshake.poll(bootstrap, 0.0) == [first]
    assert handshake.poll(bootstrap, 0.1) == []  # waiting for the ACK bit
    assert handshake.poll(ack, 0.2) == [Ctrl(ControlMode.ACK)]
    assert handshake.poll(ack, 0.22) == []
    assert handshake.poll(ack, 0.26) == [Ctrl(ControlMode.ACK)]  # re-sent every 50 ms
    assert handshake.poll(bootstrap, 0.3) == []  # bit cleared: first is done
    assert handshake.acknowledged == [first]
    assert handshake.poll(bootstrap, 0.31) == [second]  # only now the next CONFIG
    assert handshake.poll(ack, 0.35) == [Ctrl(ControlMode.ACK)]
    assert handshake.poll(DroneState.NAVDATA_DEMO, 0.4) == []
    assert handshake.idle and handshake.acknowledged == [first, second]


def test_handshake_retries_then_fails() -> None:
    handshake = ConfigHandshake(attempts=2)
    handshake.submit(config("video:video_channel", 1))
    state = DroneState(0)
    assert handshake.poll(state, 0.0) == [Config("video:video_channel", "1")]
    assert handshake.poll(state, 0.49) == []
    assert handshake.poll(state, 0.51) == [Config("video:video_channel", "1")]
    assert handshake.poll(state, 1.2) == []
    assert handshake.failed == [Config("video:video_channel", "1")] and handshake.idle


def test_handshake_clears_a_stale_ack_and_sends_ids_first() -> None:
    ids = ConfigIds("0a1b2c3d", "00000000", "11223344")
    handshake = ConfigHandshake(ids=ids)
    handshake.submit(config("video:video_channel", 1))
    assert handshake.poll(DroneState.COMMAND_ACK, 0.0) == [Ctrl(ControlMode.ACK)]
    assert handshake.poll(DroneState(0), 0.1) == [ids, Config("video:video_channel", "1")]


def test_handshake_against_the_emulator_rule_gives_nodes_datagram_sequence() -> None:
    """V3: REF + PCMD share a datagram; each CONFIG goes alone and waits for its ACK."""
    writer, parser = AtWriter(), AtParser()
    handshake = ConfigHandshake()
    handshake.submit(*demo_mode_configs())
    ack = False
    sent: list[bytes] = []
    for tick in range(40):
        now_s = tick * 0.03
        state = DroneState.COMMAND_ACK if ack else DroneState(0)
        for datagram in [*writer.pack([Ref(), Pcmd()]), *writer.pack(handshake.poll(state, now_s))]:
            sent.append(datagram)
            for received in parser.feed(datagram):
                ack = command_ack_after(ack, received.command)
    assert handshake.idle and len(handshake.acknowledged) == 2
    config_datagrams = [d for d in sent if b"CONFIG" in d]
    assert config_datagrams == [
        encode_command(c, int(d.split(b"=")[1].split(b",")[0]))
        for c, d in zip(demo_mode_configs(), config_datagrams, strict=True)
    ]
    kinds = [d.split(b"=")[0] for d in sent if not d.startswith(b"AT*REF")]
    first_ctrl = kinds.index(b"AT*CTRL")
    assert kinds.index(b"AT*CONFIG") < first_ctrl  # CONFIG, ACK seen, then CTRL 5,0
    assert sent[0] == b"AT*REF=1,290717696\rAT*PCMD=2,0,0,0,0,0\r"
    assert parser.counters.accepted == writer.counters.commands


def test_values_are_judged_only_after_the_checksum() -> None:
    packet = bytearray(encode_navdata(FLYING, 3, demo=DEMO))
    struct.pack_into("<f", packet, 16 + 12, math.nan)  # theta
    assert parse_navdata(bytes(packet)) is Rejection.BAD_CHECKSUM
    struct.pack_into("<I", packet, len(packet) - 4, sum(packet[:-8]) & 0xFFFFFFFF)
    assert parse_navdata(bytes(packet)) is Rejection.BAD_VALUE
