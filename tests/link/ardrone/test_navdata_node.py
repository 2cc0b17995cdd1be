"""Independent peer: the npm ar-drone navdata parser reports the same fields as ours, on its
own full-mode fixture and on the demo and bootstrap packets our encoder serves."""

from __future__ import annotations

import math
import random
from typing import Any

import pytest

from groundstation.link.ardrone.navdata import (
    ControlState,
    DemoData,
    DroneState,
    Navdata,
    encode_navdata,
    parse_navdata,
)
from tests.link.ardrone.node_peer import fixture_bytes, run_node

# node lib/navdata/parseNavdata.js names for the state bits, in bit order 0..31.
NODE_STATE_NAMES = [
    "flying", "videoEnabled", "visionEnabled", "controlAlgorithm", "altitudeControlAlgorithm",
    "startButtonState", "controlCommandAck", "cameraReady", "travellingEnabled", "usbReady",
    "navdataDemo", "navdataBootstrap", "motorProblem", "communicationLost", "softwareFault",
    "lowBattery", "userEmergencyLanding", "timerElapsed", "MagnometerNeedsCalibration",
    "anglesOutOfRange", "tooMuchWind", "ultrasonicSensorDeaf", "cutoutDetected",
    "picVersionNumberOk", "atCodecThreadOn", "navdataThreadOn", "videoThreadOn",
    "acquisitionThreadOn", "controlWatchdogDelay", "adcWatchdogDelay", "comWatchdogProblem",
    "emergencyLanding",
]
# node OPTION_IDS, tags 0..27.
NODE_OPTION_NAMES = [
    "demo", "time", "rawMeasures", "physMeasures", "gyrosOffsets", "eulerAngles", "references",
    "trims", "rcReferences", "pwm", "altitude", "visionRaw", "visionOf", "vision", "visionPerf",
    "trackersSend", "visionDetect", "watchdog", "adcDataFrame", "videoStream", "games",
    "pressureRaw", "magneto", "windSpeed", "kalmanPressure", "hdvideoStream", "wifi", "gps",
]
NODE_FLY_STATES = ["FLYING_OK", "FLYING_LOST_ALT", "FLYING_LOST_ALT_GO_DOWN",
                   "FLYING_ALT_OUT_ZONE", "FLYING_COMBINED_YAW", "FLYING_BRAKE",
                   "FLYING_NO_VISION"]


def assert_same(ours: Navdata, theirs: dict[str, Any]) -> None:
    assert {name: 1 if ours.state & (1 << bit) else 0
            for bit, name in enumerate(NODE_STATE_NAMES)} == theirs["droneState"]
    assert ours.sequence == theirs["sequenceNumber"]
    assert ours.vision_flag == theirs["visionFlag"]
    assert [NODE_OPTION_NAMES[tag] for tag in ours.option_tags] == theirs["options"]
    if ours.demo is None:
        assert "demo" not in theirs
        return
    demo, node = ours.demo, theirs["demo"]
    assert f"CTRL_{ControlState(demo.control_state).name}" == node["controlState"]
    assert NODE_FLY_STATES[demo.control_minor] == node["flyState"]
    assert demo.battery_pct == node["batteryPercentage"]
    # node: degrees, metres, and velocities left in mm/s in the drone's own axes.
    assert math.degrees(demo.pitch_rad) == pytest.approx(node["frontBackDegrees"], abs=1e-9)
    assert math.degrees(demo.roll_rad) == pytest.approx(node["leftRightDegrees"], abs=1e-9)
    assert math.degrees(demo.yaw_rad) == pytest.approx(
        math.remainder(-node["clockwiseDegrees"], 360.0), abs=1e-9)
    assert demo.altitude_m == node["altitudeMeters"]
    assert demo.vx_body_mps * 1000 == pytest.approx(node["velocity"]["x"], rel=1e-12, abs=1e-12)
    assert -demo.vy_body_mps * 1000 == pytest.approx(node["velocity"]["y"], rel=1e-12, abs=1e-12)
    assert -demo.vz_mps * 1000 == pytest.approx(node["velocity"]["z"], rel=1e-12, abs=1e-12)


def test_node_fixture_decodes_to_the_same_fields() -> None:
    packet = fixture_bytes("navdata.bin")
    (result,) = run_node("navdata.js", stdin=[packet.hex()])
    assert result["ok"], result
    ours = parse_navdata(packet)
    assert isinstance(ours, Navdata)
    assert_same(ours, result["navdata"])


def test_our_encoded_packets_decode_the_same_in_node() -> None:
    rng = random.Random(11)
    packets = []
    for sequence in range(1, 151):
        state = DroneState(rng.getrandbits(32) & ~DroneState.NAVDATA_BOOTSTRAP)
        demo = DemoData(
            control_state=rng.choice(list(ControlState)),
            control_minor=rng.randrange(len(NODE_FLY_STATES)),
            battery_pct=rng.randint(0, 100),
            roll_rad=rng.uniform(-0.6, 0.6),
            pitch_rad=rng.uniform(-0.6, 0.6),
            yaw_rad=rng.uniform(-math.pi, math.pi),
            altitude_m=rng.randint(0, 5000) / 1000,
            vx_body_mps=rng.uniform(-3, 3),
            vy_body_mps=rng.uniform(-3, 3),
            vz_mps=rng.uniform(-1, 1),
        )
        packets.append(encode_navdata(state, sequence, demo=demo))
    packets.append(encode_navdata(DroneState.NAVDATA_BOOTSTRAP | DroneState.COM_WATCHDOG, 1))
    results = run_node("navdata.js", stdin=[p.hex() for p in packets])
    for packet, result in zip(packets, results, strict=True):
        assert result["ok"], result
        ours = parse_navdata(packet)
        assert isinstance(ours, Navdata)
        assert_same(ours, result["navdata"])


def test_a_bad_checksum_is_rejected_by_both() -> None:
    packet = bytearray(encode_navdata(DroneState.FLYING, 9))
    packet[5] ^= 0x01
    (result,) = run_node("navdata.js", stdin=[bytes(packet).hex()])
    assert not result["ok"] and "checksum" in result["error"]
    assert not isinstance(parse_navdata(bytes(packet)), Navdata)
