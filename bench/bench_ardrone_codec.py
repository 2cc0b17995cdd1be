"""Costs of the AR.Drone 2.0 codec, each against a baseline measured in the same run.

    python bench/bench_ardrone_codec.py

- navdata: one demo packet through `NavdataDecoder.decode` (magic, options, checksum, demo
  conversion, sequence rule) vs `struct.unpack` of the 16-byte header alone, and vs
  pyardrone's own navdata parser on the same bytes;
- R2 at full size: 50,000 bad packets through the decoder, per packet;
- AT: one PCMD through `encode_command` vs pyardrone's `PCMD._pack`; one 30 Hz cycle
  (REF + PCMD) through `AtWriter.pack`; one datagram through the emulator's `AtParser`;
- video: one 320 x 240 H.264 frame through `H264Decoder.decode` vs `cv2.imdecode` of the
  same image as a JPEG, and as a share of the 66.7 ms control tick; the emulator's
  `H264Encoder.encode` as a share of the 33.3 ms frame period.
"""

from __future__ import annotations

import random
import struct
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench.timing import per_call_s, timed, versus
from groundstation.link.ardrone.at import (
    AtWriter,
    Pcmd,
    Ref,
    encode_command,
    pcmd_from_command,
)
from groundstation.link.ardrone.navdata import (
    ControlState,
    DemoData,
    DroneState,
    NavdataDecoder,
    encode_navdata,
)
from groundstation.link.ardrone.pave import PaveSplitter, pave_for_h264
from groundstation.link.h264 import H264Decoder, H264Encoder
from groundstation.types import Command
from sim_bridge.ardrone.at_parser import AtParser
from tests.link.ardrone.test_navdata_reliability import CORRUPTIONS

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    from pyardrone import at as pyat  # type: ignore[import-untyped]
    from pyardrone.navdata import NavData  # type: ignore[import-untyped]

TICK_S = 1 / 15
FRAME_PERIOD_S = 1 / 30


REPEAT = 5  # timed runs of each figure, the best kept
CALLS = 2000  # calls per run unless a figure says otherwise


def report(name: str, ours_s: float, baseline_name: str, baseline_s: float) -> None:
    print(versus(name, ours_s, baseline_name, baseline_s))


def bench_navdata() -> None:
    demo = DemoData(ControlState.FLYING, 0, 80, 0.05, -0.1, 1.2, 1.1, 0.3, -0.2, 0.05)
    packets = [encode_navdata(DroneState.FLYING | DroneState.NAVDATA_DEMO, s, demo=demo)
               for s in range(1, 200_001)]
    decoder = NavdataDecoder()
    feed = iter(packets)
    ours = per_call_s(lambda: decoder.decode(next(feed)), calls=20_000, repeat=REPEAT)
    header = struct.Struct("<IIII")
    baseline = per_call_s(lambda: header.unpack_from(packets[0]), calls=20_000, repeat=REPEAT)
    report("navdata demo packet decode", ours, "struct.unpack(header)", baseline)
    theirs = per_call_s(lambda: NavData(packets[0]), calls=5_000, repeat=REPEAT)
    report("navdata demo packet decode", ours, "pyardrone NavData", theirs)

    rng = random.Random(1)
    bad = [CORRUPTIONS[i % len(CORRUPTIONS)](rng, packets[i]) for i in range(50_000)]
    fuzz_decoder = NavdataDecoder()
    feed = iter(bad)
    fuzz_s = per_call_s(lambda: fuzz_decoder.decode(next(feed)), calls=len(bad))
    assert fuzz_decoder.counters.accepted == 0
    report("R2: 50,000 bad packets, per packet", fuzz_s, "good-packet decode", ours)


def bench_at() -> None:
    pcmd = Pcmd(1, -0.8, 0.5, 0.0, 0.25)
    theirs_pcmd = pyat.PCMD(1, -0.8, 0.5, 0.0, 0.25)
    ours = per_call_s(lambda: encode_command(pcmd, 123456), calls=CALLS, repeat=REPEAT)
    theirs = per_call_s(lambda: theirs_pcmd._pack(123456), calls=CALLS, repeat=REPEAT)
    report("AT PCMD encode", ours, "pyardrone PCMD._pack", theirs)
    writer = AtWriter()
    command = Command(forward=0.3, left=-0.1, up=0.0, yaw_ccw=0.2)
    cycle = per_call_s(lambda: writer.pack([Ref(takeoff=True), pcmd_from_command(command)]),
                       calls=CALLS, repeat=REPEAT)
    report("AT 30 Hz cycle (REF + PCMD) pack", cycle, "pyardrone PCMD._pack", theirs)
    datagram = b"".join(writer.pack([Ref(takeoff=True), pcmd]))
    parser = AtParser()
    parse = per_call_s(lambda: parser.feed(datagram), calls=CALLS, repeat=REPEAT)
    report("AT datagram (REF + PCMD) parse", parse, "our PCMD encode", ours)


def bench_video() -> None:
    y, x = np.mgrid[0:240, 0:320]
    images = [np.asarray(128 + 60 * np.sin((x + 4 * i) / 11.0) * np.cos(y / 17.0), np.uint8)
              for i in range(120)]
    encoder = H264Encoder()
    payloads, encode_all_s = timed(lambda: [encoder.encode(image) for image in images])
    encode_s = encode_all_s / len(images)
    stream = b"".join(pave_for_h264(p, frame_number=i, timestamp_ms=33 * i, width=320,
                                    height=240) for i, p in enumerate(payloads))
    frames = PaveSplitter().feed(stream)

    def decode_all() -> H264Decoder:  # a fresh decoder: the stream from its first IDR
        decoder = H264Decoder()
        for frame in frames:
            decoder.decode(frame)
        return decoder

    assert decode_all().counters.images == len(frames)
    best = per_call_s(decode_all, calls=1, repeat=REPEAT) / len(frames)
    jpeg = cv2.imencode(".jpg", images[0], [cv2.IMWRITE_JPEG_QUALITY, 90])[1]
    jpeg_s = per_call_s(lambda: cv2.imdecode(jpeg, cv2.IMREAD_GRAYSCALE), calls=300,
                        repeat=REPEAT)
    report("H.264 decode, 320x240 frame", best, "cv2.imdecode JPEG q90", jpeg_s)
    report("H.264 decode, 320x240 frame", best, "the control tick", TICK_S)
    report("H.264 encode (emulator), 320x240 frame", encode_s, "the frame period",
           FRAME_PERIOD_S)
    split_s = per_call_s(lambda: PaveSplitter().feed(stream), calls=20,
                         repeat=REPEAT) / len(frames)
    report("PaVE split, per frame", split_s, "H.264 decode", best)


if __name__ == "__main__":
    bench_navdata()
    bench_at()
    bench_video()
