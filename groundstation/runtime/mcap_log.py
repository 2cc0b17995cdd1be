"""`flight.mcap`: the flight as Foxglove opens it, written beside the flight log, and the
same messages served live on Foxglove's WebSocket protocol (`fly --foxglove`).

    writer = MirroredLogWriter(log_path, mcap_path, live=("127.0.0.1", 8766))

`MirroredLogWriter` is the flight log's writer that also hands every record to a
`FlightMcap`, which turns it into Foxglove's well-known messages (`mcap_scene`) on the
channels of `TOPICS` and keeps the record itself, verbatim, on `RECORDS_TOPIC` (what
`groundstation replay flight.mcap` reads). Both go through one `foxglove.Context`, so the
file and the live server carry the same messages. A message's log time is the header's
`unix_time_s` plus the record's `t_s`: in lockstep that is the flight's virtual clock. The
link's raw traffic is on channels of its own: a MAVLink link's frames from the .tlog after
the flight (`add_tlog`), an AR.Drone link's AT commands, navdata and PaVE headers as they go
out and come in (`record_link`, on `ARDRONE_TOPICS`), stamped with the wall clock.

Writing never takes a flight down (R15, as the flight log): a record that cannot be written
ends the MCAP side (`failure` says why), the flight log gets one `failsafe` event saying so,
and the flight goes on. Only opening the file or the server fails, before the flight.
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import json
import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
from foxglove.channels import (
    CompressedImageChannel,
    FrameTransformChannel,
    ImageAnnotationsChannel,
    LogChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import SceneUpdate
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer

from groundstation.cli_args import ipv4_address, port_number
from groundstation.errors import InputError
from groundstation.flight.events import FlightEvent
from groundstation.link.ardrone.pave import PaveHeader
from groundstation.runtime import mcap_scene
from groundstation.runtime.flight_log import (
    FLUSH_EVERY_S,
    FlightLogWriter,
    checked_record,
)
from groundstation.runtime.records import LOG_SCHEMA, event_record

if TYPE_CHECKING:
    from groundstation.runtime.camera_feed import CameraShot

log = logging.getLogger(__name__)

RECORDS_TOPIC = "/groundstation/flight_log"
LINK_TOPIC = "/groundstation/mavlink"
TOPICS = {"scene": "/scene", "pose": "/pose", "tf": "/tf", "truth": "/truth",
          "events": "/events", "camera": "/camera", "tiles": "/camera/tiles"}
DEFAULT_LIVE = ("127.0.0.1", 8766)
# The AR.Drone link's streams (`ArdroneUdpLink`'s `traffic`): topic, message encoding and
# schema (name, encoding, data). AT datagrams are ASCII, navdata the drone's binary packets.
ARDRONE_TOPICS: dict[str, tuple[str, str, foxglove.Schema]] = {
    "at": ("/ardrone/at", "ardrone.at", foxglove.Schema(name="ardrone.at", encoding="",
                                                          data=b"")),
    "navdata": ("/ardrone/navdata", "ardrone.navdata",
                foxglove.Schema(name="ardrone.navdata", encoding="", data=b"")),
    "video": ("/ardrone/video", "json", foxglove.Schema(
        name="ardrone.pave_header", encoding="jsonschema", data=json.dumps({
            "type": "object",
            "properties": {f.name: {"type": "integer"} for f in fields(PaveHeader)},
        }).encode())),
}


class FlightMcap:
    """One flight's Foxglove channels, recorded to `path` and served on `live` when given."""

    def __init__(self, path: Path, *, live: tuple[str, int] | None = None) -> None:
        self.path = path
        self.failure: str | None = None
        self.messages = 0
        self._context = context = foxglove.Context()
        try:
            self._writer: foxglove.MCAPWriter | None = foxglove.open_mcap(
                path, allow_overwrite=True, context=context)
        except Exception as exc:  # the SDK's own error type is not exported
            raise InputError(f"{path}: cannot write the MCAP file: {exc}") from None
        self.server: WebSocketServer | None = None
        self.live_url: str | None = None
        if live is not None:
            try:
                self.server = foxglove.start_server(
                    name="groundstation", host=live[0], port=live[1], context=context,
                    server_listener=_LateViewers(self._resend_scene))
                self.live_url = f"ws://{live[0]}:{self.server.port}"
            except Exception as exc:  # nothing flew: leave no file behind
                self._writer.close()
                path.unlink(missing_ok=True)
                raise InputError(f"--foxglove {live[0]}:{live[1]}: cannot serve: "
                                 f"{exc}") from None
        self._scene = SceneUpdateChannel(TOPICS["scene"], context=context)
        self._pose = PoseInFrameChannel(TOPICS["pose"], context=context)
        self._tf = FrameTransformChannel(TOPICS["tf"], context=context)
        self._truth = PoseInFrameChannel(TOPICS["truth"], context=context)
        self._events = LogChannel(TOPICS["events"], context=context)
        self._camera = CompressedImageChannel(TOPICS["camera"], context=context)
        self._tiles = ImageAnnotationsChannel(TOPICS["tiles"], context=context)
        self._records = foxglove.Channel(RECORDS_TOPIC, message_encoding="json", context=context,
                                         schema=foxglove.Schema(name=LOG_SCHEMA,
                                                                encoding="jsonschema",
                                                                data=b'{"type": "object"}'))
        self._link: dict[str, foxglove.Channel] = {}
        # The scene as it stands (the room, the current path, the obstacles): logged once
        # each when it changes, so it is sent again to a viewer that subscribes later.
        self._standing: dict[str, SceneUpdate] = {}
        self._last_ns = 0  # the latest log time, for what is sent again
        self._start_ns = 0
        self._flushed_s = -math.inf
        self._margin_m = 0.0
        self._altitude_m = 0.0

    def add(self, record: Mapping[str, Any], line: bytes) -> None:
        """Log one flight-log record and its `line` in the flight log; the first failure
        ends the file (R15), not the live server."""
        if self._writer is None and self.server is None:
            return
        try:
            self._add(record, line)
            self._flush_when_due()
        except Exception as exc:  # whatever the SDK raises: the flight goes on
            self._fail(str(exc))

    def add_camera(self, time_s: float, shot: CameraShot) -> None:
        """One camera shot (the runtime's `CameraFeed`, at its bounded rate) and its tiles,
        at flight time `time_s`; a failure ends the file, as `add`'s."""
        if self._writer is None and self.server is None:
            return
        t_ns = self._start_ns + round(time_s * 1e9)
        try:
            self._camera.log(mcap_scene.camera_image(shot.jpeg, t_ns), log_time=t_ns)
            self._tiles.log(mcap_scene.tile_outlines(shot.tiles, t_ns), log_time=t_ns)
            self._flush_when_due()
        except Exception as exc:  # whatever the SDK raises: the flight goes on
            self._fail(str(exc))

    def record_link(self, stream: str, data: bytes, time_ns: int) -> None:
        """One datagram or header of the AR.Drone link's `stream` (`ARDRONE_TOPICS`), as it
        went out or came in at `time_ns` (Unix); a failure ends the file, as `add`'s."""
        if self._writer is None and self.server is None:
            return
        try:
            channel = self._link.get(stream)
            if channel is None:  # only an AR.Drone flight has these channels
                topic, encoding, schema = ARDRONE_TOPICS[stream]
                channel = self._link[stream] = foxglove.Channel(
                    topic, message_encoding=encoding, schema=schema, context=self._context)
            channel.log(data, log_time=time_ns)
            self._flush_when_due()
        except Exception as exc:  # whatever the SDK raises: the flight goes on
            self._fail(str(exc))

    def add_tlog(self, tlog: Path) -> int:
        """The .tlog's MAVLink frames, as they were timed, on `LINK_TOPIC`; how many."""
        from pymavlink import mavutil  # only a MAVLink flight has a .tlog

        if self._writer is None or not tlog.is_file():  # after the flight: the file only
            return 0
        channel = foxglove.Channel(LINK_TOPIC, message_encoding="mavlink", context=self._context,
                                   schema=foxglove.Schema(name="mavlink", encoding="", data=b""))
        frames = 0
        try:
            reader = mavutil.mavlink_connection(str(tlog), robust_parsing=True)
            while (message := reader.recv_msg()) is not None:
                if message.get_type() != "BAD_DATA":
                    channel.log(bytes(message.get_msgbuf()),
                                log_time=int(message._timestamp * 1e9))
                    frames += 1
            reader.close()
        except Exception as exc:
            self._fail(f"{tlog}: {exc}")
        return frames

    def close(self) -> None:
        if self.server is not None:
            self.server.stop()
            self.server = None
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception as exc:
                self._fail(str(exc))
            self._writer = None

    def _flush_when_due(self) -> None:
        # The SDK's writer only says it failed when flushed (until then it logs each message
        # it drops): every FLUSH_EVERY_S (one chunk each time), as the flight log.
        now_s = time.monotonic()
        if self._writer is not None and now_s - self._flushed_s >= FLUSH_EVERY_S:
            self._flushed_s = now_s
            self._writer.flush()

    def _fail(self, why: str) -> None:
        self.failure = f"{self.path}: {why}"
        log.warning("flight.mcap: writing failed (%s): no more MCAP messages", self.failure)
        if self._writer is not None:
            with contextlib.suppress(Exception):
                self._writer.close()
            self._writer = None

    def _add(self, record: Mapping[str, Any], line: bytes) -> None:
        kind, t_ns = record["kind"], self._start_ns + round(float(record["t_s"] or 0.0) * 1e9)
        if kind == "header":
            self._start_ns = t_ns = round(float(record.get("unix_time_s", 0.0)) * 1e9)
            self._margin_m = float(record["planner"]["safety_margin_m"])
            self._altitude_m = float(record["scenario"]["mission"]["altitude_m"])
            self._log_scene("room", mcap_scene.room_scene(record, t_ns), t_ns)
        elif kind == "tick" and record.get("estimate") and record["estimate"]["x_m"] is not None:
            e, telemetry = record["estimate"], record.get("telemetry") or {}
            pose, transform = mcap_scene.pose_in_room(
                e["x_m"], e["y_m"], telemetry.get("altitude_m") or 0.0, e["yaw_rad"] or 0.0, t_ns)
            self._pose.log(pose, log_time=t_ns)
            self._tf.log(transform, log_time=t_ns)
        elif kind == "truth":
            pose, _ = mcap_scene.pose_in_room(record["x_m"], record["y_m"], record["z_m"],
                                              record["yaw_rad"], t_ns)
            self._truth.log(pose, log_time=t_ns)
        elif kind == "path":
            self._log_scene("path", mcap_scene.path_scene(record, self._altitude_m, t_ns), t_ns)
        elif kind == "obstacles":
            self._log_scene("obstacles", mcap_scene.obstacles_scene(record, self._margin_m, t_ns),
                            t_ns)
        elif kind == "event":
            self._events.log(mcap_scene.event_log(record, t_ns), log_time=t_ns)
        # As the flight log has it (non-finite numbers as null), for `replay`.
        self._records.log(line.rstrip(b"\n"), log_time=t_ns)
        self._last_ns = max(self._last_ns, t_ns)
        self.messages += 1

    def _log_scene(self, part: str, update: SceneUpdate, t_ns: int) -> None:
        self._standing[part] = update
        self._scene.log(update, log_time=t_ns)

    def _resend_scene(self, topic: str) -> None:
        """A live viewer subscribed to `topic` (on the server's thread): the scene as it
        stands goes out again, to every sink (the same entities by id, so the file's scene
        and the other viewers' are unchanged)."""
        if topic != TOPICS["scene"]:
            return
        try:
            for update in list(self._standing.values()):
                self._scene.log(update, log_time=self._last_ns)
        except Exception as exc:  # whatever the SDK raises: the viewer misses the scene
            log.warning("flight.mcap: cannot send the scene to a new viewer: %s", exc)


class _LateViewers(ServerListener):
    """Tells the flight's MCAP side which channel a live viewer subscribed to."""

    def __init__(self, subscribed: Callable[[str], None]) -> None:
        self._subscribed = subscribed

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._subscribed(channel.topic)


class MirroredLogWriter(FlightLogWriter):
    """The flight log's writer, also handing every record to `mcap`."""

    def __init__(self, path: Path, mcap_path: Path, *,
                 live: tuple[str, int] | None = None) -> None:
        super().__init__(path)
        self._mcap_told = False
        try:
            self.mcap = FlightMcap(mcap_path, live=live)
        except InputError:
            super().close()
            path.unlink(missing_ok=True)
            raise

    def append(self, record: Mapping[str, Any], now_s: float, *, pin: bool = False) -> bytes:
        line = super().append(record, now_s, pin=pin)
        self.mcap.add(record, line)
        # One event for the lost MCAP (R15), whichever write failed: a record, a camera
        # shot or the link's traffic.
        if not self._mcap_told and self.mcap.failure is not None:
            self._mcap_told = True
            event = FlightEvent(float(record.get("t_s") or 0.0), "failsafe",
                                f"flight.mcap: writing failed ({self.mcap.failure}): the "
                                "flight log goes on", {"failure": self.mcap.failure})
            super().append(event_record(event), now_s, pin=True)
        return line

    def close(self) -> None:
        self.mcap.close()
        super().close()


def read_mcap_records(path: Path) -> list[dict[str, Any]]:
    """The flight-log records an MCAP file keeps on `RECORDS_TOPIC`, in the order they were
    written (the emulator's truth comes after the flight, as in the flight log)."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with path.open("rb") as stream:
            messages = make_reader(stream).iter_messages(topics=[RECORDS_TOPIC],
                                                         log_time_order=False)
            return [checked_record(json.loads(message.data), f"{path}: record {number}")
                    for number, (_, _, message) in enumerate(messages, start=1)]
    except OSError as exc:
        raise InputError(f"{path}: cannot read the MCAP file: {exc.strerror or exc}") from None
    except (McapError, ValueError, EOFError) as exc:
        raise InputError(f"{path}: not a readable MCAP flight log: {exc}") from None


def live_address(text: str) -> tuple[str, int]:
    """`--foxglove HOST:PORT`: a loopback IPv4 address to serve on (the live server takes
    no credential, so it is never on another interface) and a port (0: any free one)."""
    host, _, port = text.rpartition(":")
    try:
        address = ipv4_address(host), port_number(port)
    except argparse.ArgumentTypeError:
        address = None
    if address is None or not ipaddress.IPv4Address(address[0]).is_loopback:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT on loopback, such as "
                                         f"127.0.0.1:8766 (a port in 0..65535), got {text!r}")
    return address
