"""Costs of the MAVLink link, each against a baseline measured in the same run.

    python bench/bench_link.py [--inputs 100000]

- R1 at full size: the seeded fuzz inputs (random bytes, truncations, bit flips, lying
  lengths, fuzzed message ids) through `MavlinkCodec.decode_datagram`, per input, against a
  bare pymavlink loop (`MAVLink.parse_buffer` in robust mode) on the same datagrams; with the
  counter invariant checked and the outcome of every kind;
- valid telemetry (ATTITUDE + LOCAL_POSITION_NED datagrams) decoded and assembled into
  `Telemetry`, against the bare pymavlink loop;
- MANUAL_CONTROL encoding (with the NaN and range guard) against pymavlink's encode + pack;
- R1 over a real socket: the same inputs sent by another process at a fixed rate to a
  `MavlinkUdpLink` talking to a pymavlink vehicle; event-loop lag (5 ms probes) p50 / p99 /
  max during the burst against the same probe with the link idle, and the R1 goal of a
  p99 under 10 ms.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pymavlink.dialects.v20 import common as mavlink

from bench.timing import elapsed_s, per_call_s, percentiles, versus
from groundstation.link.mavlink.codec import MavlinkCodec
from groundstation.link.mavlink.telemetry import TelemetryAssembler
from groundstation.types import Command
from tests.link.fuzz_inputs import fuzz_inputs
from tests.link.mavlink.peer import MavlinkPeer
from tests.link.mavlink.test_adapter import listen_link
from tests.support.ports import free_udp_port

SEED = 20_160_601
SEND_RATE_HZ = 20_000.0


def bare_pymavlink(datagrams: list[bytes]) -> float:
    """Seconds per datagram of pymavlink's own parser."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True

    def parse_all() -> None:
        for data in datagrams:
            parser.parse_buffer(data)

    return elapsed_s(parse_all) / len(datagrams)


def ours(datagrams: list[bytes], assemble: bool = False) -> tuple[float, MavlinkCodec]:
    """Seconds per datagram of `MavlinkCodec` (and the assembler), and the codec."""
    codec = MavlinkCodec()
    assembler = TelemetryAssembler()

    def decode_all() -> None:
        for i, data in enumerate(datagrams):
            for frame in codec.decode_datagram(data):
                if assemble:
                    assembler.update(frame.message, i * 1e-3)

    return elapsed_s(decode_all) / len(datagrams), codec


def bench_fuzz(count: int) -> list[bytes]:
    inputs = list(fuzz_inputs(SEED, count))
    datagrams = [item.data for item in inputs]
    ours_s, codec = ours(datagrams)
    bare_s = bare_pymavlink(datagrams)
    c = codec.counters
    kinds: dict[str, int] = {}
    for item in inputs:
        kinds[item.kind] = kinds.get(item.kind, 0) + 1
    print(f"R1 codec, {count:,} fuzz inputs ({', '.join(f'{k} {v}' for k, v in kinds.items())})")
    print("  " + versus("decode_datagram, per input", ours_s, "bare pymavlink parse_buffer",
                        bare_s, width=30))
    outcomes = {k: v for k, v in c.as_dict().items() if k in (*c.REJECTIONS, "accepted") and v}
    print(f"  frames {c.rx_frames:,} = accepted + rejections {c.accepted + c.rejected():,} "
          f"({'balanced' if c.balanced() else 'NOT BALANCED'}); {outcomes}")
    return datagrams


def bench_valid(count: int) -> None:
    vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    datagrams = []
    for i in range(count // 2):
        for message in (vehicle.attitude_encode(i, 0.1, -0.1, 0.5, 0, 0, 0),
                        vehicle.local_position_ned_encode(i, 1, 2, -1, 0.2, 0.1, 0)):
            datagrams.append(bytes(message.pack(vehicle)))
            vehicle.seq = (vehicle.seq + 1) % 256
    ours_s, codec = ours(datagrams, assemble=True)
    bare_s = bare_pymavlink(datagrams)
    print(f"valid telemetry, {len(datagrams):,} datagrams (accepted "
          f"{codec.counters.accepted:,})")
    print("  " + versus("decode + assemble, per datagram", ours_s, "bare pymavlink", bare_s,
                        width=30))


def bench_encode() -> None:
    codec = MavlinkCodec()
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    cmd = Command(forward=0.3, left=-0.2, up=0.1, yaw_ccw=0.05)
    ours_s = per_call_s(lambda: codec.manual_control(cmd, 1), calls=50_000)
    bare_s = per_call_s(lambda: mav.manual_control_encode(1, 300, 200, 100, -50, 0).pack(mav),
                        calls=50_000)
    print(versus("MANUAL_CONTROL encode", ours_s, "pymavlink encode + pack", bare_s, width=32))


SENDER = """
import socket, sys, time
sys.path.insert(0, {root!r})
from tests.link.fuzz_inputs import fuzz_inputs
sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
batch = 50  # sent together, then sleep to the next batch's time: a steady rate, no spinning
data = [item.data for item in fuzz_inputs({seed}, {count})]
start = time.perf_counter()
for i in range(0, len(data), batch):
    for d in data[i:i + batch]:
        sock.sendto(d, ("127.0.0.1", {port}))
    time.sleep(max(0.0, start + (i + batch) / {rate} - time.perf_counter()))
print(time.perf_counter() - start)
"""


async def loop_lags_ms(duration_s: float | None, until: asyncio.Future[object] | None,
                       ) -> list[float]:
    loop = asyncio.get_running_loop()
    lags: list[float] = []
    end = loop.time() + (duration_s or 0.0)
    while (until is not None and not until.done()) or (until is None and loop.time() < end):
        start = loop.time()
        await asyncio.sleep(0.005)
        lags.append((loop.time() - start - 0.005) * 1000)
    return lags


def summary(lags: list[float]) -> str:
    p50, p99, worst = percentiles(lags, (50, 99, 100))
    return f"p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {worst:.2f} ms ({len(lags)} probes)"


async def bench_udp(count: int) -> None:
    port = free_udp_port()
    async with MavlinkPeer(gcs_addr=("127.0.0.1", port)) as peer, listen_link(port) as link:
        await asyncio.sleep(0.5)
        idle = await loop_lags_ms(2.0, None)
        before = link.counters["rx_datagrams"] - peer.datagrams_sent
        process = await asyncio.create_subprocess_exec(
            sys.executable, "-c",
            SENDER.format(root=str(Path(__file__).resolve().parent.parent), rate=SEND_RATE_HZ,
                          seed=SEED, count=count, port=port),
            stdout=asyncio.subprocess.PIPE)
        done = asyncio.ensure_future(process.communicate())
        burst = await loop_lags_ms(None, done)
        sent_s = float((await done)[0])
        await asyncio.sleep(0.3)
        c = link.counters
        received = c["rx_datagrams"] - peer.datagrams_sent - before  # the fuzz ones
        balanced = c["rx_frames"] == c["accepted"] + sum(
            c[k] for k in MavlinkCodec().counters.REJECTIONS)
        print(f"R1 over UDP: {count:,} inputs at {count / sent_s:,.0f}/s from another process; "
              f"about {received:,} read (the peer's own traffic taken off; UDP may drop under "
              f"load), counters "
              f"{'balanced' if balanced else 'NOT BALANCED'}, link "
              f"{'still connected' if link.connected else 'LOST'}")
        print(f"  loop lag idle:  {summary(idle)}")
        p99_idle, p99_burst = (percentiles(lags, (99,))[0] for lags in (idle, burst))
        print(f"  loop lag burst: {summary(burst)}; p99 ratio burst/idle "
              f"{p99_burst / max(p99_idle, 1e-3):.1f}; R1 goal p99 < 10 ms: "
              f"{'met' if p99_burst < 10 else 'NOT met'}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--inputs", type=int, default=100_000)
    args = parser.parse_args()
    bench_fuzz(args.inputs)
    bench_valid(args.inputs)
    bench_encode()
    asyncio.run(bench_udp(args.inputs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
