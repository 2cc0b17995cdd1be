"""R1: the MAVLink receive path under seeded garbage (the full 100,000 are in bench/)."""

from __future__ import annotations

import asyncio
import math
import socket
import statistics

import pytest

from groundstation.link.mavlink.codec import WHITELIST, CodecCounters, MavlinkCodec
from groundstation.types import Telemetry
from tests.link.fuzz_inputs import fuzz_inputs, valid_frames
from tests.link.mavlink.peer import MavlinkPeer
from tests.link.mavlink.test_adapter import listen_link
from tests.support.ports import free_udp_port

SEED = 20_160_601
CODEC_INPUTS = 20_000
UDP_INPUTS = 6_000


def _delta(before: dict[str, int], after: dict[str, int]) -> dict[str, int]:
    return {k: after[k] - before[k] for k in (*CodecCounters.REJECTIONS, "accepted")
            if after[k] != before[k]}


def test_every_input_is_counted_once_and_only_whitelisted_finite_frames_pass() -> None:
    codec = MavlinkCodec()
    kinds: dict[str, int] = {}
    for item in fuzz_inputs(SEED, CODEC_INPUTS):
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
            for name in frame.message.get_fieldnames():
                value = getattr(frame.message, name)
                if isinstance(value, float):
                    assert math.isfinite(value), where
    c = codec.counters
    assert c.balanced(), c.as_dict()
    assert c.rx_datagrams == CODEC_INPUTS
    assert min(kinds.values()) > CODEC_INPUTS // 10  # every kind well represented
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


async def test_the_link_survives_a_burst_and_the_loop_stays_responsive() -> None:
    port = free_udp_port()
    lags_s: list[float] = []
    telemetry: list[Telemetry] = []
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        loop = asyncio.get_running_loop()

        async def probe() -> None:
            while True:
                start = loop.time()
                await asyncio.sleep(0.005)
                lags_s.append(loop.time() - start - 0.005)

        async def watch() -> None:
            async for sample in link.telemetry():
                telemetry.append(sample)

        tasks = [asyncio.ensure_future(probe()), asyncio.ensure_future(watch())]
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            sent = 0
            start_rx = link.counters["rx_datagrams"]
            for item in fuzz_inputs(SEED + 1, UDP_INPUTS):
                attacker.sendto(item.data, ("127.0.0.1", port))
                sent += 1
                if sent % 50 == 0:  # pace the burst: let the link read what was sent
                    async with asyncio.timeout(2.0):
                        while link.counters["rx_datagrams"] - start_rx < sent:
                            await asyncio.sleep(0)
            await asyncio.sleep(0.3)
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        counters = link.counters
        assert counters["rx_datagrams"] - start_rx >= sent  # nothing lost on loopback
        codec_counters = CodecCounters(**{k: counters[k] for k in CodecCounters().as_dict()})
        assert codec_counters.balanced()
        assert link.connected  # no task died: still talking
        await link.arm(timeout=2.0)
        assert peer.state.armed
    assert telemetry and all(
        all(math.isfinite(v) for v in (t.roll_rad, t.pitch_rad, t.yaw_rad, t.altitude_m,
                                       t.vx_body_mps, t.vy_body_mps, t.vz_mps))
        for t in telemetry)
    lags_ms = sorted(1000 * lag for lag in lags_s)
    p99_ms = lags_ms[int(0.99 * (len(lags_ms) - 1))]
    print(f"loop lag during the burst: median {statistics.median(lags_ms):.2f} ms, "
          f"p99 {p99_ms:.2f} ms, max {lags_ms[-1]:.2f} ms over {len(lags_ms)} probes")
    assert p99_ms < 50.0, "generous: the bench measures the real figure"


@pytest.mark.parametrize("flag", [0x02, 0x80])
def test_unknown_incompat_flags_end_the_datagram(flag: int) -> None:
    frame = bytearray(valid_frames()[1])
    frame[2] = flag
    codec = MavlinkCodec()
    assert codec.decode_datagram(bytes(frame) + valid_frames()[1]) == []
    assert codec.counters.rx_bad_incompat == 1 and codec.counters.rx_frames == 1
