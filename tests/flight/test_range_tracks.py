"""Range objects that move become tracks with their velocity, static boxes do not, a walking
box leaves no trail of boxes in the static map, and neither does one taken away unseen. The
sweeps are the emulator's own range sensor's (sim_bridge.range_sensor) over its world."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from groundstation.flight.moving import MovingObstacle
from groundstation.flight.obstacle_map import Box, ObstacleMap
from groundstation.flight.range_tracks import SeenClear, clusters, seen_through
from groundstation.scenario import MovingObstacle as WalkingBox
from groundstation.types import Pose, RangeReading
from sim_bridge.config import RangeNoiseParams, RangeSensorParams
from sim_bridge.range_sensor import RangeScan, RangeSensor
from sim_bridge.world import Box as WorldBox
from sim_bridge.world import Disc, World, moving_box

ROOM = WorldBox(0.0, 0.0, 3.5, 3.5)
SCAN_HZ = 10.0  # OBSTACLE_DISTANCE's rate in the emulator
# The velocity's error once the track is found moving: every estimate within the first, their
# median within the second. (The centroid of a face that enters or leaves the range slides at
# half the box's speed: the first estimates are slow, the filter averages that out.)
SPEED_TOLERANCE_MPS = 0.2
MEDIAN_TOLERANCE_MPS = 0.08

PoseAt = Callable[[float], Pose]
Said = list[tuple[float, tuple[MovingObstacle, ...], int]]  # t_s, `moving(t_s)`, boxes then


def sensor(world: World) -> RangeSensor:
    """The emulator's default range sensor (90 deg, 18 sectors, 1 m) with 2 cm noise."""
    params = RangeSensorParams(noise=RangeNoiseParams(enabled=True, std_m=0.02))
    return RangeSensor(params, 1.0, world, np.random.default_rng(7))


def hover(x_m: float, y_m: float, yaw_rad: float) -> PoseAt:
    return lambda _t: Pose(x_m, y_m, 1.2, yaw_rad=yaw_rad)


def sweep(world: World, pose_at: PoseAt, duration_s: float,
          peers: Callable[[float], list[MovingObstacle]] | None = None, *,
          whole_sweep: bool = True) -> tuple[ObstacleMap, Said]:
    """Scan at SCAN_HZ for `duration_s` into an obstacle map; what `moving` said after each,
    and how many boxes the static map had."""
    scanner = sensor(world)
    omap = ObstacleMap(Box(0.0, 0.0, 3.5, 3.5), known=[])
    said = []
    for k in range(int(duration_s * SCAN_HZ)):
        t = k / SCAN_HZ
        pose = pose_at(t)
        reading = as_reading(scanner.scan(pose, t), t)
        omap.add_scan(pose.x_m, pose.y_m, pose.yaw_rad, reading.hits(), time_s=t,
                      moving=peers(t) if peers else (),
                      seen=SeenClear.of(reading) if whole_sweep else None)
        said.append((t, omap.moving(t), len(omap.boxes())))
    return omap, said


def as_reading(scan: RangeScan, t_s: float) -> RangeReading:
    """The sweep as the ground station receives it: sectors that saw something, and not."""
    seen = [(b, d) for b, d in zip(scan.bearings_rad, scan.distances_m, strict=True)
            if d is not None]
    return RangeReading(t_s, tuple(b for b, _ in seen), tuple(d for _, d in seen),
                        tuple(b for b, d in zip(scan.bearings_rad, scan.distances_m,
                                                strict=True) if d is None),
                        scan.min_range_m, scan.max_range_m, scan.sector_width_rad)


def walking(speed_mps: float) -> WalkingBox:
    """A 0.4 x 0.3 m box walking across the room along y, 0.8 m in front of the drone."""
    return WalkingBox(path=((1.5, 0.6), (1.5, 2.9)), width_m=0.4, depth_m=0.3,
                      speed_mps=speed_mps)


@pytest.mark.parametrize("speed_mps", [0.3, 0.6])
def test_a_walking_box_is_one_moving_track_with_its_velocity(speed_mps: float) -> None:
    box = walking(speed_mps)
    world = World(ROOM, (), (), (box,))
    omap, said = sweep(world, hover(0.5, 1.75, 0.0), 2.3 / speed_mps)
    seen = [(t, m) for t, m, _ in said if m]
    assert seen, "never found moving"
    keys = {o.key for _, found in seen for o in found}
    assert len(keys) == 1 and next(iter(keys)).startswith("track:")
    errors = []
    for t, (track,) in seen:
        if track.seen_s < t:
            continue  # not seen this scan: the same estimate again
        errors.append(math.hypot(track.vx_mps, track.vy_mps - speed_mps))
        assert errors[-1] < SPEED_TOLERANCE_MPS, t
        # Its centre is on the box's near face, which its disc covers.
        true = moving_box(box, track.seen_s)
        assert true.x_min_m - 0.05 <= track.x_m <= true.x_max_m
        assert true.y_min_m - track.radius_m <= track.y_m <= true.y_max_m + track.radius_m
        assert 0.0 < track.sigma_m < 0.05
    assert len(errors) > 10 and float(np.median(errors)) < MEDIAN_TOLERANCE_MPS
    # Found moving early: within 1.5 s of the box coming into range (its near face at x =
    # 1.3 m, 0.8 m ahead, is within 1 m for |y - 1.75| < 0.6 m; its centre 0.15 m below).
    entered_s = (1.75 - 0.6 - 0.15 - 0.6) / speed_mps
    assert seen[0][0] - entered_s < 1.5
    # Its first hits made boxes, taken back out once it was found moving: no trail.
    assert max(n for t, _, n in said if t < seen[0][0]) > 0
    assert omap.boxes() == [] and all(n == 0 for t, _, n in said if t >= seen[0][0])


def test_without_the_whole_sweep_nothing_is_found_moving() -> None:
    """Only the hits, not what the sweep saw through: speed alone does not make a track
    moving, and the walking box stays in the static map (the map as it was before tracks)."""
    world = World(ROOM, (), (), (walking(0.3),))
    omap, said = sweep(world, hover(0.5, 1.75, 0.0), 6.0, whole_sweep=False)
    assert all(not found for _, found, _ in said)
    assert omap.boxes() and any(t.speed_mps() > 0.2 for t in omap.tracker.tracks.values())


def test_a_static_box_approached_while_turning_is_no_track() -> None:
    world = World(ROOM, (WorldBox(1.6, 1.5, 2.1, 2.0),), (False,))

    def approach(t: float) -> Pose:  # 0.3 m/s towards it, the heading swinging by 20 deg
        return Pose(0.4 + 0.3 * t, 1.75 + 0.05 * math.sin(t), 1.2,
                    yaw_rad=0.35 * math.sin(1.5 * t))

    omap, said = sweep(world, approach, 3.0)
    assert all(not found for _, found, _ in said)
    assert not any(track.moving for track in omap.tracker.tracks.values())
    boxes = omap.boxes()  # its near face, and maybe a corner's hits
    assert any(b.y_m < 1.6 and b.y_m + b.depth_m > 1.9 for b in boxes)
    for b in boxes:
        assert b.x_m >= 1.5 and b.x_m + b.width_m <= 1.7 and 1.45 <= b.y_m <= 2.05


# A real-time flight's estimates (t_s, x_m, y_m, yaw_rad) beside fig14_room's unknown box,
# re-planning around it: the heading swings at up to 3 rad/s.
SWINGING = np.array([
    (7.27, 0.857, 0.832, 0.651), (7.54, 0.917, 0.891, 0.688), (7.81, 0.944, 0.961, 0.913),
    (7.94, 0.95, 1.007, 0.961), (8.07, 0.961, 1.012, 0.85), (8.2, 0.988, 0.996, 0.501),
    (8.34, 1.03, 0.943, 0.134), (8.47, 1.046, 0.904, -0.074), (8.6, 1.067, 0.896, -0.083),
    (8.74, 1.092, 0.908, 0.005), (8.87, 1.097, 0.929, 0.158), (9.0, 1.07, 0.965, 0.52),
    (9.14, 1.029, 0.997, 0.902), (9.27, 1.006, 1.012, 1.275), (9.41, 0.995, 1.026, 1.535),
    (9.6, 1.033, 1.043, 1.518), (10.0, 1.08, 1.047, 1.475)])


def swinging_at(t_s: float) -> tuple[float, float, float]:
    return (float(np.interp(t_s, SWINGING[:, 0], SWINGING[:, 1])),
            float(np.interp(t_s, SWINGING[:, 0], SWINGING[:, 2])),
            float(np.interp(t_s, SWINGING[:, 0], SWINGING[:, 3])))


def swing_past_a_static_box(lead_s: float, *, tell_turns: bool) -> tuple[ObstacleMap, int]:
    """Scan the box from the swinging flight, each sweep placed with the pose `lead_s` ahead
    of when it was taken; the map, and after how many scans it said something moved."""
    world = World(ROOM, (WorldBox(1.6, 1.35, 2.1, 1.85),), (False,))
    scanner = sensor(world)
    omap = ObstacleMap(Box(0.0, 0.0, 3.5, 3.5), known=[])
    said_moving = 0
    for k in range(27):
        t = SWINGING[0, 0] + k / SCAN_HZ
        x, y, yaw = swinging_at(t)
        reading = as_reading(scanner.scan(Pose(x, y, 1.2, yaw_rad=yaw), t), t)
        turn = (swinging_at(t + 0.05)[2] - swinging_at(t - 0.05)[2]) / 0.1
        omap.add_scan(*swinging_at(t + lead_s), reading.hits(), time_s=t,
                      seen=SeenClear.of(reading), turn_radps=turn if tell_turns else 0.0)
        said_moving += bool(omap.moving(t))
    return omap, said_moving


@pytest.mark.parametrize("lead_s", [0.0, 0.035])
def test_sweeps_taken_while_turning_fast_do_not_tell_what_moves(lead_s: float) -> None:
    """A sweep placed with a heading a few milliseconds off, while the drone turns at
    3 rad/s, puts a static face where the next sweep sees through it; such sweeps still map
    the box but judge no motion."""
    omap, said_moving = swing_past_a_static_box(lead_s, tell_turns=True)
    assert said_moving == 0
    assert not any(track.moving for track in omap.tracker.tracks.values())
    boxes = omap.boxes()  # by its faces (a heading 0.1 rad off places a hit 0.1 m off)
    assert boxes and all(b.x_m >= 1.4 and b.x_m + b.width_m <= 2.3 and b.y_m >= 1.15
                         and b.y_m + b.depth_m <= 2.05 for b in boxes)
    if lead_s > 0:  # the trap is real: judged on every sweep, the box is found moving
        assert swing_past_a_static_box(lead_s, tell_turns=False)[1] > 0


def test_a_box_that_stops_stays_a_track_until_it_is_stale() -> None:
    box = WalkingBox(path=((1.5, 1.0), (1.5, 1.9)), width_m=0.4, depth_m=0.3, speed_mps=0.4)
    world = World(ROOM, (), (), (box,))
    omap, said = sweep(world, hover(0.5, 1.75, 0.0), 5.0)
    last_t, (track,), _ = said[-1]
    assert math.hypot(track.vx_mps, track.vy_mps) < 0.1  # stopped at (1.5, 1.9)
    assert omap.boxes() == []  # still a moving obstacle, not a box
    stale_s = omap.tracker.params.stale_s
    assert omap.moving(last_t + stale_s + 0.1) == ()  # not seen since: aged out


def test_hits_on_a_peer_are_neither_box_nor_track() -> None:
    world = World(ROOM, (), ())

    def peer_at(t: float) -> tuple[float, float]:
        return (1.4, 1.2 + 0.4 * t)

    def peers(t: float) -> list[MovingObstacle]:
        x, y = peer_at(t)
        world.place_vehicle("bravo", Disc(x, y, 0.2, present=True))
        return [MovingObstacle("peer:bravo", x, y, 0.0, 0.4, 0.2, 0.02, t)]

    omap, said = sweep(world, hover(0.5, 1.75, 0.0), 2.0, peers=peers)
    assert omap.boxes() == [] and all(not found for _, found, _ in said)
    assert omap.tracker.tracks == {}
    assert omap.ignored == 0
    # Without the peer's disc the same hits are an object (the test sees something).
    alone, _ = sweep(world, hover(0.5, 1.75, 0.0), 2.0, peers=lambda t: peers(t)[:0])
    assert alone.tracker.tracks


def test_clusters_are_chains_of_near_hits() -> None:
    points = np.array([[0.0, 0.0], [0.15, 0.0], [0.3, 0.0], [1.0, 0.0], [0.45, 0.1]])
    groups = clusters(points, gap_m=0.2)
    assert [g.tolist() for g in groups] == [[0, 1, 2, 4], [3]]


def scan_into(omap: ObstacleMap, world: World, pose_at: PoseAt, from_s: float,
              duration_s: float) -> None:
    """Steady sweeps of `world` at SCAN_HZ from `from_s` for `duration_s` into `omap`."""
    scanner = sensor(world)
    for k in range(int(duration_s * SCAN_HZ)):
        t = from_s + k / SCAN_HZ
        pose = pose_at(t)
        reading = as_reading(scanner.scan(pose, t), t)
        omap.add_scan(pose.x_m, pose.y_m, pose.yaw_rad, reading.hits(), time_s=t,
                      seen=SeenClear.of(reading))


def test_a_box_taken_away_unseen_moving_leaves_no_box_once_seen_through() -> None:
    """A cart pushed out of sight between two sweeps is never a moving track: its cells are
    cleared once steady sweeps see through them (3 sweeps), and count as freed."""
    cart = WorldBox(1.3, 1.5, 1.7, 2.0)
    omap = ObstacleMap(Box(0.0, 0.0, 3.5, 3.5), known=[])
    here = hover(0.5, 1.75, 0.0)
    scan_into(omap, World(ROOM, (cart,), (False,)), here, 0.0, 2.0)
    assert omap.boxes() and omap.freed == 0
    scan_into(omap, World(ROOM, (), ()), here, 2.0, 0.2)
    assert omap.boxes()  # two sweeps through it: not yet
    scan_into(omap, World(ROOM, (), ()), here, 2.2, 0.2)
    assert omap.boxes() == [] and omap.freed > 0


@pytest.mark.parametrize("lateral_m", [0.3, 0.6])
def test_a_static_box_flown_past_keeps_its_faces(lateral_m: float) -> None:
    """Flown past at 0.4 m/s facing along the way, the box is seen ever more obliquely and
    then from its side; what the sweeps see through never clears a place it stands on."""
    box = WorldBox(1.5, 1.0, 1.9, 1.4)
    world = World(ROOM, (box,), (False,))
    omap = ObstacleMap(Box(0.0, 0.0, 3.5, 3.5), known=[])

    def past(t: float) -> Pose:
        return Pose(1.5 - lateral_m, 0.2 + 0.4 * t, 1.2, yaw_rad=math.pi / 2)

    scan_into(omap, world, past, 0.0, 6.0)
    boxes = omap.boxes()
    assert any(b.x_m <= 1.55 and b.y_m < 1.35 and b.y_m + b.depth_m > 1.05 for b in boxes)
    for b in boxes:  # every box is on the true one (to the range noise)
        assert b.x_m >= 1.4 and b.x_m + b.width_m <= 2.0
        assert b.y_m >= 0.9 and b.y_m + b.depth_m <= 1.5


def test_sweeps_judged_together_answer_as_each_alone() -> None:
    # A front sweep of 3 sectors and an all-round one of 8 (padded when stacked), from two
    # poses; points behind, ahead, beyond a hit and across the +-pi seam of the bearings.
    front = SeenClear(np.radians([-30.0, 0.0, 30.0]), np.array([math.inf, 0.6, 2.0]),
                      math.radians(30.0), 3.0)
    bearings = np.radians(np.arange(8) * 45.0 - 180.0)  # the first sector centred on -pi
    around = SeenClear(bearings, np.where(np.arange(8) == 0, 1.0, math.inf),
                       math.radians(45.0), 3.0)
    views = [((0.0, 0.0, 0.0), front), ((2.0, 0.0, math.pi / 2), around)]
    points = np.array([[1.0, 0.0], [0.4, 0.0], [-1.0, 0.0], [1.0, 0.5], [2.05, -0.5],
                       [1.95, -0.5], [2.0, -2.0], [2.0, 2.9], [2.8, 0.0]])
    together = seen_through(views, points, 0.15, 0.1)
    for k, (pose, view) in enumerate(views):
        np.testing.assert_array_equal(together[k], view.through(pose, points, 0.15, 0.1))
    # Ahead of the front's 0.6 m hit: not seen; short of it: seen; behind: out of view.
    assert together[0].tolist()[:4] == [False, True, False, True]
    # From (2, 0) facing +y, -pi is along -y: its sector saw something at 1 m, so the
    # points 0.5 m that way, on either side of the seam, are seen through and the one 2 m
    # that way is not; so is a point where nothing was seen, but not one at the range's end.
    assert together[1].tolist()[4:] == [True, True, False, False, True]
