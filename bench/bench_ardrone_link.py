"""The AR.Drone link's video: latency and decode cost, each against a baseline of the same run.

    python bench/bench_ardrone_link.py [--seconds 8]

The emulator (`sim_bridge.ardrone`) and the ground station's adapter
(`ArdroneUdpLink`) run in this process, in real time, over loopback sockets; the drone takes
off in the default scenario and hovers while turning slowly, so the camera streams real,
changing P frames.

- latency, render -> decoded frame: from the moment the emulator starts rendering a frame to
  the moment the ground station's `frames()` stream hands out its decoded BGR image (encode,
  PaVE, TCP, H.264 decode and the mailbox included), as a share of the 66.7 ms control period;
  also up to `receive_time_s` (the bytes arrived, before decoding); and how far the adapter's
  `capture_time_s` (mapped through the navdata time option) is from the true render time, as
  a share of the 33.3 ms frame period;
- decode cost per frame: the same stream, recorded by a second TCP client, through
  `PaveSplitter` + `H264Decoder` + grey-to-BGR, against `cv2.imdecode` of the same images as
  JPEGs of the MJPEG camera's quality (85) to BGR: the MAVLink link's camera path.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
from functools import partial
from pathlib import Path
from typing import Any

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import elapsed_s, percentiles, timed, versus
from groundstation.link.ardrone.adapter import ArdroneUdpLink
from groundstation.link.ardrone.params import ArdroneParams
from groundstation.link.ardrone.pave import PaveFrame, PaveSplitter
from groundstation.link.h264 import H264Decoder
from groundstation.scenario import load_scenario
from groundstation.types import CameraFrame, Command
from sim_bridge.ardrone.endpoint import open_ardrone
from sim_bridge.clock import RealTimeClock
from sim_bridge.config import sim_config_from_scenario
from sim_bridge.drone import SimDrone
from sim_bridge.runner import Runner

SCENARIO = Path(__file__).resolve().parent.parent / "configs" / "fig14_room.toml"
CONTROL_PERIOD_S = 1 / 15
JPEG_QUALITY = 85


async def record_stream(port: int, into: bytearray, stop: asyncio.Event) -> None:
    """A second client on the video port: the raw PaVE bytes, for the decode-cost run."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    try:
        while not stop.is_set():
            try:
                async with asyncio.timeout(0.2):
                    chunk = await reader.read(65536)
            except TimeoutError:
                continue
            if not chunk:
                return
            into += chunk
    finally:
        writer.close()


async def fly(seconds: float) -> tuple[dict[str, list[float]], bytes]:
    loop = asyncio.get_running_loop()
    scenario = load_scenario(SCENARIO)
    sim = SimDrone(scenario, sim_config_from_scenario(scenario), seed=1)
    runner = Runner(sim)
    endpoint = await open_ardrone(sim, host="127.0.0.1", port_base=0, now=runner.sync)
    runner.add(endpoint)
    clock = RealTimeClock()
    renders: list[tuple[float, float]] = []  # (loop time the render began, sim time)
    capture = sim.capture_frame

    def timed_capture() -> Any:
        renders.append((loop.time(), sim.time_s))
        return capture()

    sim.capture_frame = timed_capture  # type: ignore[method-assign]
    stop = asyncio.Event()
    emulator = asyncio.create_task(runner.run_realtime(clock, stop, stop_at_mission_end=False))
    at, navdata, video = endpoint.ports
    uri = f"ardrone://127.0.0.1?at_port={at}&navdata_port={navdata}&video_port={video}"
    figures: dict[str, list[float]] = {"decoded": [], "received": [], "stamp": []}
    recorded = bytearray()
    try:
        async with ArdroneUdpLink.from_uri(uri, ArdroneParams()) as link:
            await link.takeoff(timeout=15.0)
            recorder = asyncio.create_task(record_stream(video, recorded, stop))
            offset_s = loop.time() - clock.now_s()  # sim time -> loop time
            first = len(renders)
            end = loop.time() + seconds
            frames = link.frames()
            while loop.time() < end:
                link.send_command(Command(yaw_ccw=0.15))
                frame: CameraFrame = await anext(frames)
                handed_out = loop.time()
                if frame.sequence >= len(renders) or frame.sequence < first:
                    continue
                started, sim_t = renders[frame.sequence]  # frames are numbered as rendered
                figures["decoded"].append(handed_out - started)
                figures["received"].append(frame.receive_time_s - started)
                figures["stamp"].append(frame.capture_time_s - (sim_t + offset_s))
            stop.set()
            await recorder
    finally:
        stop.set()
        await emulator
        endpoint.close()
    return figures, bytes(recorded)


def decode_costs(stream: bytes) -> tuple[list[float], list[float], int]:
    splitter, decoder = PaveSplitter(), H264Decoder()
    h264_s: list[float] = []
    images: list[np.ndarray] = []

    def to_bgr(frame: PaveFrame) -> list[np.ndarray]:  # as the link hands it out
        greys = decoder.decode(frame)
        for grey in greys:
            cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
        return greys

    for frame in splitter.feed(stream):
        greys, elapsed = timed(partial(to_bgr, frame))
        if greys:
            h264_s.append(elapsed)
            images.append(greys[0])
    jpegs = [cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])[1]
             for im in images]
    jpeg_s = [elapsed_s(partial(cv2.imdecode, data, cv2.IMREAD_COLOR)) for data in jpegs]
    return h264_s, jpeg_s, len(stream) // max(1, len(images))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--seconds", type=float, default=8.0, help="hover time measured")
    args = parser.parse_args()
    figures, stream = asyncio.run(fly(args.seconds))
    ms = 1000.0
    print(f"video latency over {len(figures['decoded'])} frames "
          f"(control period {CONTROL_PERIOD_S * ms:.1f} ms):")
    for key, what in (("decoded", "render -> decoded frame handed out"),
                      ("received", "render -> bytes received")):
        p50, p95, worst = percentiles(figures[key], (50, 95, 100))
        print(f"  {what:36s} p50 {p50 * ms:6.2f} ms ({p50 / CONTROL_PERIOD_S:.3f} x period), "
              f"p95 {p95 * ms:6.2f} ms ({p95 / CONTROL_PERIOD_S:.3f} x), max {worst * ms:6.2f} ms")
    errors = [abs(e) for e in figures["stamp"]]
    p50, p95, worst = percentiles(errors, (50, 95, 100))
    print(f"  capture_time_s - true render time: p50 {p50 * ms:.2f} ms, p95 {p95 * ms:.2f} ms "
          f"({p95 / (1 / 30):.3f} x the 33.3 ms frame period), max {worst * ms:.2f} ms")
    h264_s, jpeg_s, bytes_per_frame = decode_costs(stream)
    h264_mean, jpeg_mean = statistics.fmean(h264_s), statistics.fmean(jpeg_s)
    print(f"decode cost per frame over {len(h264_s)} frames of the flight's stream "
          f"({bytes_per_frame} bytes each on average):")
    print(f"  H.264 (PaVE payload -> BGR) p95 {percentiles(h264_s, (95,))[0] * ms:.3f} ms")
    print("  " + versus("H.264 mean", h264_mean, f"JPEG q{JPEG_QUALITY} (cv2.imdecode) mean",
                        jpeg_mean, width=12))
    print("  " + versus("H.264 mean", h264_mean, "the control period", CONTROL_PERIOD_S,
                        width=12))


if __name__ == "__main__":
    main()
