"""Seeded receive-path inputs for R1 (shared by the test and bench/bench_link.py).

Kinds: random bytes; valid frames truncated at a random offset; valid frames with 1 to 3
bytes flipped; valid frames whose length byte lies; frames with a fuzzed message id and a
CRC that is right for that id when the dialect knows it. `expect` names the one counter the
input must raise, when that is certain.
"""

from __future__ import annotations

import random
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import WHITELIST


@dataclass(frozen=True)
class FuzzInput:
    kind: str
    data: bytes
    expect: str | None  # the single counter this input raises, when known
    single: bool  # exactly one outcome (one frame candidate)


def valid_frames(sysid: int = 1) -> list[bytes]:
    """Real frames of whitelisted and other messages, MAVLink 2 and 1."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    messages: list[Any] = [
        mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 129, 0, 4),
        mav.attitude_encode(1000, 0.1, -0.2, 1.0, 0.0, 0.0, 0.0),
        mav.local_position_ned_encode(1000, 1.0, 2.0, -1.2, 0.1, 0.2, 0.0),
        mav.sys_status_encode(0, 0, 0, 0, 11000, -1, 75, 0, 0, 0, 0, 0, 0),
        mav.extended_sys_state_encode(0, mavlink.MAV_LANDED_STATE_IN_AIR),
        mav.command_ack_encode(400, 0, 0, 0, 255, 190),
        mav.obstacle_distance_encode(0, 0, [150] * 36 + [65535] * 36, 10, 10, 500, 0.0, 0.0, 12),
        mav.statustext_encode(4, b"fuzz pool", 0, 0),
        mav.video_stream_information_encode(1, 1, 0, 1, 30.0, 320, 240, 0, 0, 64, b"cam",
                                            b"http://127.0.0.1:1/x", 0, 0),
        mav.gps_raw_int_encode(0, 3, 1, 2, 3, 4, 5, 6, 7, 8),
        mav.vfr_hud_encode(1.0, 2.0, 90, 50, 10.0, 0.5),
        mav.param_value_encode(b"GS_PARAM", 1.5, 9, 10, 1),
    ]
    frames = []
    for message in messages:
        frames.append(bytes(message.pack(mav)))
        mav.seq = (mav.seq + 1) % 256
    frames.append(bytes(mav.attitude_encode(5, 0.0, 0.0, 0.0, 0, 0, 0).pack(mav,
                                                                             force_mavlink1=True)))
    return frames


def _crc(body: bytes, crc_extra: int) -> bytes:
    crc = mavlink.x25crc(body)
    crc.accumulate(bytes((crc_extra,)))
    return struct.pack("<H", crc.crc)


def fuzzed_id_frame(rng: random.Random) -> FuzzInput:
    known = sorted(mavlink.mavlink_map)
    msgid = rng.choice(known) if rng.random() < 0.5 else rng.randrange(1 << 24)
    payload = rng.randbytes(rng.randint(1, 60))
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, rng.randrange(256), 1, 1,
                         msgid & 0xFFFF, msgid >> 16)
    cls = mavlink.mavlink_map.get(msgid)
    crc = _crc(header[1:] + payload, cls.crc_extra) if cls else rng.randbytes(2)
    if cls is None:
        expect: str | None = "rx_unknown_msgid"
    elif cls.msgname not in WHITELIST:
        expect = "rx_not_whitelisted"
    else:
        expect = None  # accepted, or dropped as NaN / out of range / undecodable
    return FuzzInput("fuzzed_msgid", header + payload + crc, expect, single=True)


def fuzz_inputs(seed: int, count: int) -> Iterator[FuzzInput]:
    rng = random.Random(seed)
    pool = valid_frames()
    for _ in range(count):
        roll = rng.random()
        frame = rng.choice(pool)
        if roll < 0.25:
            yield FuzzInput("random", rng.randbytes(rng.randint(0, 300)), None, single=False)
        elif roll < 0.5:
            cut = rng.randrange(len(frame))
            yield FuzzInput("truncated", frame[:cut], "rx_truncated", single=True)
        elif roll < 0.7:
            mutated = bytearray(frame)
            for _ in range(rng.randint(1, 3)):
                mutated[rng.randrange(len(mutated))] ^= 1 << rng.randrange(8)
            yield FuzzInput("mutated", bytes(mutated), None, single=False)
        elif roll < 0.85:
            lying = bytearray(frame)
            lying[1] = (lying[1] + rng.randint(1, 255)) % 256
            longer = lying[1] > frame[1]
            yield FuzzInput("lying_length", bytes(lying), "rx_truncated" if longer else None,
                            single=longer)
        else:
            yield fuzzed_id_frame(rng)
