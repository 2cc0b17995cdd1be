"""MAVLink 2 signing in the codec both sides decode with: R8's matrix of bad frames, and
timestamps that never go back across a restart."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from groundstation.link.mavlink.codec import STALE_TICKS, MavlinkCodec, enable_signing
from groundstation.link.mavlink.signing import first_timestamp, load_key, ticks
from sim_bridge.mavlink.firmware import HANDLED

EACH = 1000
KEY = bytes(range(32))
WRONG_KEY = bytes(range(1, 33))


def gcs(key: bytes | None, timestamp: int, link_id: int = 0) -> Any:
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        enable_signing(mav, key, timestamp, link_id)
    return mav


def flight_messages(mav: Any) -> Iterator[Any]:
    """Arm, take off, then stick setpoints, over and over."""
    while True:
        yield mav.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                      1, 0, 0, 0, 0, 0, 0)
        yield mav.command_long_encode(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 1)
        yield mav.manual_control_encode(1, 1000, 0, 0, 0, 0)


def frames(mav: Any, count: int, *, mavlink1: bool = False,
           edit: Callable[[int, bytearray], None] | None = None) -> list[bytes]:
    out = []
    messages = flight_messages(mav)
    for k in range(count):
        frame = bytearray(next(messages).pack(mav, force_mavlink1=mavlink1))
        if edit is not None:
            edit(k, frame)
        out.append(bytes(frame))
    return out


def flip_signature_bit(k: int, frame: bytearray) -> None:
    frame[-6 + (k % 48) // 8] ^= 1 << (k % 8)


def vehicle_codec(now: int) -> MavlinkCodec:
    return MavlinkCodec(sysid=1, compid=1, whitelist=HANDLED, accept_signed=True,
                        accounting="datagram", signing_key=KEY, signing_timestamp=now)


def test_r8_no_bad_frame_is_accepted_and_the_next_valid_one_is() -> None:
    now = ticks(time.time())
    codec = vehicle_codec(now)
    operator = gcs(KEY, now)
    sent_before = frames(operator, EACH)  # to be replayed
    for frame in sent_before:
        assert codec.decode_datagram(frame)
    before = codec.counters.as_dict()
    bad = {
        "rx_unsigned": frames(gcs(None, 0), EACH) + frames(operator, EACH, mavlink1=True),
        "rx_bad_sig": frames(gcs(WRONG_KEY, now + 10), EACH)
        + frames(operator, EACH, edit=flip_signature_bit),
        "rx_sig_replay": sent_before,
        "rx_sig_stale": frames(gcs(KEY, now - 2 * STALE_TICKS, link_id=7), EACH),
    }
    accepted = [f for batch in bad.values() for frame in batch for f in
                codec.decode_datagram(frame)]
    after = codec.counters.as_dict()
    assert sum(len(batch) for batch in bad.values()) == 6 * EACH
    assert accepted == []
    assert {name: after[name] - before[name] for name in (*bad, "accepted")} == {
        "rx_unsigned": 2 * EACH, "rx_bad_sig": 2 * EACH, "rx_sig_replay": EACH,
        "rx_sig_stale": EACH, "accepted": 0}
    assert codec.counters.balanced()
    (valid,) = codec.decode_datagram(frames(operator, 1)[0])
    assert valid.msg_type == "COMMAND_LONG" and valid.sysid == 255


def test_a_forged_signature_cannot_move_a_stream_clock_forward() -> None:
    # pymavlink's check_signature records a frame's timestamp before checking its signature;
    # here a forged frame from the future must not make the operator's frames "replays".
    now = ticks(time.time())
    codec = vehicle_codec(now)
    forged = frames(gcs(WRONG_KEY, now + 10**9), 1)
    assert codec.decode_datagram(forged[0]) == []
    assert codec.decode_datagram(frames(gcs(KEY, now), 1)[0])


def test_without_a_key_signed_frames_are_read_unverified_at_the_vehicle() -> None:
    codec = MavlinkCodec(sysid=1, compid=1, whitelist=HANDLED, accept_signed=True)
    assert codec.decode_datagram(frames(gcs(WRONG_KEY, 5), 1)[0])


def test_signed_frames_go_out_with_rising_timestamps() -> None:
    now = ticks(time.time())
    codec = MavlinkCodec(signing_key=KEY, signing_timestamp=now)
    first, second = codec.heartbeat(), codec.heartbeat()
    stamps = [int.from_bytes(f[-12:-6], "little") for f in (first, second)]
    assert stamps == [now, now + 1] and codec.signing_timestamp == now + 2


def test_the_outgoing_timestamp_never_goes_back_after_a_restart(tmp_path: Path) -> None:
    path = tmp_path / "mavlink.key"
    path.write_bytes(bytes(range(32)))
    os.chmod(path, 0o600)
    key = load_key(path)
    unix_s = time.time()
    first = first_timestamp(key, unix_s)
    assert first == ticks(unix_s)
    # Restarted at once, and then with the wall clock an hour behind: still later.
    again = first_timestamp(key, unix_s)
    assert again == first + 1
    assert first_timestamp(key, unix_s - 3600) == again + 1
    assert (tmp_path / "mavlink.key.timestamp").stat().st_mode & 0o077 == 0
