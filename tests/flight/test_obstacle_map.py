"""Range hits become boxes; walls, known obstacles, strays and NaN do not."""

from __future__ import annotations

import math

from groundstation.flight.obstacle_map import Box, ObstacleMap, ObstacleMapParams

ROOM = Box(0.0, 0.0, 3.5, 3.5)


def face_hits(x_m: float, y_from_m: float, y_to_m: float, pose: tuple[float, float],
              n: int = 30) -> list[tuple[float, float]]:
    """Hits on a vertical face at x = x_m seen from `pose` facing +x."""
    out = []
    for k in range(n):
        y = y_from_m + (y_to_m - y_from_m) * k / (n - 1)
        dx, dy = x_m - pose[0], y - pose[1]
        out.append((math.atan2(dy, dx), math.hypot(dx, dy)))
    return out


def test_a_seen_face_becomes_one_box_after_enough_hits() -> None:
    omap = ObstacleMap(ROOM, known=[], params=ObstacleMapParams(cell_m=0.1, min_hits=3))
    pose = (0.5, 1.75)
    hits = face_hits(2.05, 1.55, 1.95, pose, n=5)  # one hit in each of five cells
    assert not omap.add_scan(*pose, 0.0, hits, time_s=0.0)
    assert not omap.add_scan(*pose, 0.0, hits, time_s=0.0)
    assert omap.boxes() == []
    assert omap.add_scan(*pose, 0.0, hits, time_s=0.0)
    boxes = omap.boxes()
    assert len(boxes) == 1
    box = boxes[0]
    # The box spans the hits (the face at x = 2.05 m), not the cells (2.0 .. 2.1 m), and
    # is the least thickness thick, centred on them.
    assert math.isclose(box.x_m, 2.04) and math.isclose(box.width_m, 0.02)
    assert math.isclose(box.y_m, 1.55) and math.isclose(box.y_m + box.depth_m, 1.95)
    assert not omap.add_scan(*pose, 0.0, hits, time_s=0.0)  # nothing new


def test_walls_known_obstacles_and_nan_are_ignored() -> None:
    known = Box(1.0, 1.0, 0.5, 0.5)
    omap = ObstacleMap(ROOM, known=[known], params=ObstacleMapParams(min_hits=1))
    pose = (0.3, 1.2)
    wall = face_hits(3.5, 0.5, 3.0, pose, n=10)
    inside_known = face_hits(1.2, 1.1, 1.4, pose, n=10)
    nan = [(math.nan, 1.0), (0.0, math.inf)]
    assert not omap.add_scan(*pose, 0.0, wall + inside_known + nan, time_s=0.0)
    assert omap.boxes() == []
    assert omap.ignored == 22


def test_yaw_rotates_the_hits_into_the_room_frame() -> None:
    omap = ObstacleMap(ROOM, known=[], params=ObstacleMapParams(min_hits=1))
    # Facing +y (yaw 90 deg), a hit 1 m straight ahead lands 1 m further along +y.
    omap.add_scan(1.75, 1.0, math.pi / 2, [(0.0, 1.0)], time_s=0.0)
    (box,) = omap.boxes()
    assert box.contains(1.75, 2.0)


def test_an_l_shape_is_merged_into_few_boxes() -> None:
    omap = ObstacleMap(ROOM, known=[], params=ObstacleMapParams(cell_m=0.1, min_hits=1))
    pose = (0.5, 0.5)
    points = [(2.05, 1.05 + 0.1 * k) for k in range(5)]
    points += [(2.05 + 0.1 * k, 1.05) for k in range(1, 5)]
    hits = [(math.atan2(y - pose[1], x - pose[0]), math.hypot(x - pose[0], y - pose[1]))
            for x, y in points]
    omap.add_scan(*pose, 0.0, hits, time_s=0.0)
    boxes = omap.boxes()
    assert len(boxes) == 2
    for x, y in points:  # every hit is in a box (to rounding)
        assert any(b.x_m - 1e-9 <= x <= b.x_m + b.width_m + 1e-9
                   and b.y_m - 1e-9 <= y <= b.y_m + b.depth_m + 1e-9 for b in boxes)


def test_hits_just_off_a_known_obstacle_are_that_obstacle() -> None:
    known = Box(2.4, 0.4, 0.5, 0.6)
    omap = ObstacleMap(ROOM, known=[known], params=ObstacleMapParams(min_hits=1,
                                                                    known_margin_m=0.1))
    pose = (1.5, 0.7)
    # A face a centimetre short of the known box (range quantisation, pose error) ...
    assert not omap.add_scan(*pose, 0.0, face_hits(2.39, 0.5, 0.9, pose, n=5), time_s=0.0)
    # ... is the known box; one 20 cm short is something else.
    assert omap.add_scan(*pose, 0.0, face_hits(2.2, 0.5, 0.9, pose, n=5), time_s=0.0)
    assert omap.ignored == 5
