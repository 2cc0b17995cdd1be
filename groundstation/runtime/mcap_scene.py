"""The flight log's records as Foxglove's well-known messages (docs/mcap.md), pure values.

The room frame is `room` (docs/frames.md: x, y on the floor, z up); the drone's body frame
is `drone`. Obstacles are drawn as boxes `OBSTACLE_HEIGHT_M` tall: the scenario gives them
a footprint only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from foxglove.messages import (
    Color,
    CompressedImage,
    CubePrimitive,
    FrameTransform,
    ImageAnnotations,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point2,
    Point3,
    PointsAnnotation,
    PointsAnnotationType,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)

ROOM_FRAME, DRONE_FRAME, CAMERA_FRAME = "room", "drone", "camera"
OBSTACLE_HEIGHT_M = 2.0
KNOWN, SENSED, INFLATION = (Color(r=0.4, g=0.4, b=0.45, a=0.9), Color(r=0.95, g=0.5, b=0.1, a=0.9),
                            Color(r=0.95, g=0.5, b=0.1, a=0.2))
WALLS, PATH = Color(r=0.1, g=0.1, b=0.1, a=1.0), Color(r=0.1, g=0.4, b=0.9, a=1.0)
TILE = Color(r=0.1, g=0.85, b=0.3, a=1.0)
TILE_NOT_READ = Color(r=0.6, g=0.6, b=0.6, a=1.0)


def stamp(unix_ns: int) -> Timestamp:
    return Timestamp(unix_ns // 1_000_000_000, unix_ns % 1_000_000_000)


def _yaw(yaw_rad: float) -> Quaternion:
    return Quaternion(z=math.sin(yaw_rad / 2.0), w=math.cos(yaw_rad / 2.0))


def _box(box: Mapping[str, float], color: Color, margin_m: float = 0.0) -> CubePrimitive:
    width, depth = box["width_m"] + 2 * margin_m, box["depth_m"] + 2 * margin_m
    centre = Vector3(x=box["x_m"] + box["width_m"] / 2, y=box["y_m"] + box["depth_m"] / 2,
                     z=OBSTACLE_HEIGHT_M / 2)
    return CubePrimitive(pose=Pose(position=centre, orientation=_yaw(0.0)),
                         size=Vector3(x=width, y=depth, z=OBSTACLE_HEIGHT_M), color=color)


def _entity(entity_id: str, unix_ns: int, **primitives: Any) -> SceneUpdate:
    return SceneUpdate(entities=[SceneEntity(timestamp=stamp(unix_ns), frame_id=ROOM_FRAME,
                                             id=entity_id, **primitives)])


def room_scene(header: Mapping[str, Any], unix_ns: int) -> SceneUpdate:
    """The walls and the obstacles known before the flight, from the header's snapshot."""
    scenario = header["scenario"]
    r = scenario["room"]
    corners = [Point3(x=x, y=y) for x, y in ((r["x_min_m"], r["y_min_m"]),
               (r["x_max_m"], r["y_min_m"]), (r["x_max_m"], r["y_max_m"]),
               (r["x_min_m"], r["y_max_m"]))]
    walls = LinePrimitive(type=LinePrimitiveLineType.LineLoop, thickness=0.03, points=corners,
                          color=WALLS, pose=Pose(position=Vector3(), orientation=_yaw(0.0)))
    known = [_box(o, KNOWN) for o in scenario["obstacles"] if o.get("known", True)]
    return _entity("room", unix_ns, lines=[walls], cubes=known)


def obstacles_scene(record: Mapping[str, Any], margin_m: float, unix_ns: int) -> SceneUpdate:
    """The sensed obstacles, each with its safety inflation around it."""
    sensed: Sequence[Mapping[str, float]] = record["sensed"]
    cubes = [*(_box(b, SENSED) for b in sensed), *(_box(b, INFLATION, margin_m) for b in sensed)]
    return _entity("sensed", unix_ns, cubes=cubes)


def path_scene(record: Mapping[str, Any], altitude_m: float, unix_ns: int) -> SceneUpdate:
    points = [Point3(x=p[0], y=p[1], z=altitude_m) for p in record["waypoints"]]
    line = LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.04, points=points,
                         color=PATH, pose=Pose(position=Vector3(), orientation=_yaw(0.0)))
    return _entity("path", unix_ns, lines=[line])


def pose_in_room(x_m: float, y_m: float, z_m: float, yaw_rad: float,
                 unix_ns: int) -> tuple[PoseInFrame, FrameTransform]:
    """The drone's pose in the room, and the same as the room-to-drone transform."""
    position, turn = Vector3(x=x_m, y=y_m, z=z_m), _yaw(yaw_rad)
    return (PoseInFrame(timestamp=stamp(unix_ns), frame_id=ROOM_FRAME,
                        pose=Pose(position=position, orientation=turn)),
            FrameTransform(timestamp=stamp(unix_ns), parent_frame_id=ROOM_FRAME,
                           child_frame_id=DRONE_FRAME, translation=position, rotation=turn))


def event_log(record: Mapping[str, Any], unix_ns: int) -> Log:
    level = LogLevel.Warning if record["event"] == "failsafe" else LogLevel.Info
    return Log(timestamp=stamp(unix_ns), level=level, message=record["message"],
               name=record["event"])


def camera_image(jpeg: bytes, unix_ns: int) -> CompressedImage:
    return CompressedImage(timestamp=stamp(unix_ns), frame_id=CAMERA_FRAME, data=jpeg,
                           format="jpeg")


def tile_outlines(tiles: Sequence[tuple[tuple[int, int], Sequence[tuple[float, float]], bool]],
                  unix_ns: int) -> ImageAnnotations:
    """Each tile's frame as a line loop on the image: green when the fix read it, grey when
    it was in view and not read. Foxglove's pixel origin is the corner of the first pixel,
    OpenCV's (the outlines') its centre: half a pixel apart."""
    loops = [PointsAnnotation(timestamp=stamp(unix_ns), type=PointsAnnotationType.LineLoop,
                              points=[Point2(x=u + 0.5, y=v + 0.5) for u, v in corners],
                              outline_color=TILE if read else TILE_NOT_READ, thickness=2.0)
             for _code, corners, read in tiles]
    return ImageAnnotations(points=loops)
