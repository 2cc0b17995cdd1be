"""R1: the MAVLink receive path under seeded garbage: the plan's 100,000 inputs (marked
realtime: CI runs them), and a fifth of them in the fast tier. The event-loop lag during the
burst is a timing figure: bench/bench_link.py measures it against an idle loop."""

from __future__ import annotations

import asyncio
import math
import socket

import pytest

from groundstation.link.mavlink.codec import WHITELIST, CodecCounters, MavlinkCodec
from groundstation.link.mavlink.telemetry import TelemetryAssembler
from groundstation.types import Telemetry
from tests.link.fuzz_inputs import fuzz_inputs, valid_frames
from tests.link.mavlink.peer import MavlinkPeer
from tests.link.mavlink.test_adapter import listen_link
from tests.support.ports import free_udp_port

SEED = 20_160_601
R1_INPUTS = 100_000
INPUT_COUNTS = [20_000, pytest.param(R1_INPUTS, marks=pytest.mark.realtime)]


def _finite(sample: Telemetry) -> bool:
    return all(math.isfinite(v) for v in (
        sample.roll_rad, sample.pitch_rad, sample.yaw_rad, sample.altitude_m,
        sample.vx_body_mps, sample.vy_body_mps, sample.vz_mps))


def _delta(before: dict[str, int], after: dict[str, int]) -> dict[str, int]:
    return {k: after[k] - before[k] for k in (*CodecCounters.REJECTIONS, "accepted")
            if after[k] != before[k]}


@pytest.mark.parametrize("count", INPUT_COUNTS)
def test_every_input_is_counted_once_and_only_whitelisted_finite_frames_pass(count: int,
                                                                            ) -> None:
    codec = MavlinkCodec()
    assembler = TelemetryAssembler()  # what planning and control are given
    kinds: dict[str, int] = {}
    for i, item in enumerate(fuzz_inputs(SEED, count)):
        kinds[item.kind] = kinds.get(item.kind, 0) + 1
        before = codec.counters.as_dict()
        frames = codec.decode_datagram(item.data)
        outcome = _delta(before, codec.counters.as_dict())
        where = f"seed {SEED}, {item.kind} input {item.data.hex()}"
        assert sum(outcome.values()) >= 1, where
        if item.single:
            assert sum(outcome.values()) == 1, f"{where}: {outcome}"
        if item.expect is not None:
            assert outcome.get(item.expect) == 1, f"{where}: {outcome}"
        for frame in frames:
            assert frame.msg_type in WHITELIST, where
            # Floats the ground station never reads may be NaN ("unknown"); what it reads not.
            sample = assembler.update(frame.message, i * 1e-3)
            assert sample is None or _finite(sample), where
    c = codec.counters
    assert c.balanced(), c.as_dict()
    assert c.rx_datagrams == count
    assert min(kinds.values()) > count // 10  # every kind well represented
    for name in ("rx_truncated", "rx_bad_crc", "rx_bad_magic", "rx_unknown_msgid",
                 "rx_not_whitelisted", "accepted", "rx_bad_incompat"):
        assert getattr(c, name) > 0, name


def test_truncation_at_every_offset_of_every_frame() -> None:
    codec = MavlinkCodec()
    cuts = 0
    for frame in valid_frames():
        for cut in range(len(frame)):
            assert codec.decode_datagram(frame[:cut]) == []
            cuts += 1
    assert codec.counters.rx_truncated == cuts
    assert codec.counters.balanced()


@pytest.mark.parametrize("count", INPUT_COUNTS)
async def test_the_link_survives_a_burst_and_still_obeys_its_vehicle(count: int) -> None:
    port = free_udp_port()
    telemetry: list[Telemetry] = []
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:

        async def watch() -> None:
            async for sample in link.telemetry():
                telemetry.append(sample)

        watcher = asyncio.ensure_future(watch())
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            sent = 0
            start_rx = link.counters["rx_datagrams"]
            for item in fuzz_inputs(SEED + 1, count):
                attacker.sendto(item.data, ("127.0.0.1", port))
                sent += 1
                if sent % 50 == 0:  # pace the burst: let the link read what was sent
                    async with asyncio.timeout(2.0):
                        while link.counters["rx_datagrams"] - start_rx < sent:
                            await asyncio.sleep(0)
            await asyncio.sleep(0.3)
        watcher.cancel()
        await asyncio.gather(watcher, return_exceptions=True)
        counters = link.counters
        assert counters["rx_datagrams"] - start_rx >= sent  # nothing lost on loopback
        codec_counters = CodecCounters(**{k: counters[k] for k in CodecCounters().as_dict()})
        assert codec_counters.balanced()
        assert link.connected  # no task died: still talking
        await link.arm(timeout=2.0)
        assert peer.state.armed
    assert telemetry and all(_finite(t) for t in telemetry)


@pytest.mark.parametrize("flag", [0x02, 0x80])
def test_unknown_incompat_flags_end_the_datagram(flag: int) -> None:
    frame = bytearray(valid_frames()[1])
    frame[2] = flag
    codec = MavlinkCodec()
    assert codec.decode_datagram(bytes(frame) + valid_frames()[1]) == []
    assert codec.counters.rx_bad_incompat == 1 and codec.counters.rx_frames == 1
