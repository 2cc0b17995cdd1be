"""The core's peers (flight/peers.py) and its right-of-way and re-plan discs (flight/traffic.py)."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from groundstation.flight.moving import MovingObstacle, PeerObservation
from groundstation.flight.peers import PeerTracker
from groundstation.flight.traffic import Traffic, TrafficParams
from groundstation.planning.geometry import Point
from groundstation.planning.moving_obstacles import flown, least_slack_m


def seen(vehicle: str, t: float, x: float, *, phase: str = "follow", vx: float = 0.3,
         path: tuple[tuple[float, float], ...] = ()) -> PeerObservation:
    return PeerObservation(vehicle, t, phase, x, 1.0, vx, 0.0, 0.25, 0.05, path)


def test_the_newest_observation_of_each_peer_counts() -> None:
    tracker = PeerTracker(stale_s=1.0)
    tracker.update([seen("bravo", 1.0, 0.5), seen("charlie", 1.0, 2.0)])
    tracker.update([seen("bravo", 0.5, 9.0), seen("bravo", 1.5, 0.7)])  # an old one: ignored
    moving = {m.key: m for m in tracker.moving(1.6)}
    assert set(moving) == {"peer:bravo", "peer:charlie"}
    assert moving["peer:bravo"].x_m == 0.7 and moving["peer:bravo"].seen_s == 1.5
    assert moving["peer:bravo"].vx_mps == 0.3


def test_a_silent_peer_stays_at_its_last_place_standing_still() -> None:
    tracker = PeerTracker(stale_s=1.0)
    tracker.update([seen("bravo", 1.0, 0.5, path=((3.0, 1.0),))])
    fresh = tracker.moving(1.5)[0]
    assert fresh.vx_mps == 0.3 and fresh.intent == ((3.0, 1.0),)
    (silent,) = tracker.moving(60.0)  # never dropped
    assert (silent.x_m, silent.vx_mps, silent.intent, silent.seen_s) == (0.5, 0.0, (), 1.0)


def test_a_peer_on_the_ground_is_no_obstacle() -> None:
    tracker = PeerTracker()
    tracker.update([seen("bravo", 1.0, 0.5, phase="landed")])
    assert tracker.moving(1.0) == ()


def peer(name: str, x: float, vx: float) -> MovingObstacle:
    return MovingObstacle(f"peer:{name}", x, 1.0, vx, 0.0, 0.2, 0.05, 10.0)


TRAFFIC = TrafficParams(replan_every_s=1.0, imminent_s=1.5, deadlock_s=6.0, detour_m=0.2)
MOVING = TRAFFIC.moving(body_radius_m=0.2, safety_margin_m=0.25)


def test_the_vehicle_with_the_way_avoids_the_other_only_where_it_is() -> None:
    alpha, bravo = Traffic("alpha", MOVING, TRAFFIC), Traffic("bravo", MOVING, TRAFFIC)
    towards = peer("bravo", 2.0, -0.3)
    assert alpha.as_treated(towards).vx_mps == 0.0  # alpha has the way over bravo
    assert bravo.as_treated(peer("alpha", 2.0, -0.3)).vx_mps == -0.3
    far = (-5.0, -5.0)
    assert len(alpha.boxes([towards], 10.0, far, far)) == 1
    assert len(bravo.boxes([peer("alpha", 2.0, -0.3)], 10.0, far, far)) == len(MOVING.offsets_s)


def test_a_disc_over_the_goal_is_left_out_one_over_the_start_shrunk() -> None:
    traffic = Traffic("bravo", MOVING, TRAFFIC)
    alpha = peer("alpha", 2.0, 0.0)
    start, goal = (0.5, 1.0), (3.3, 3.3)
    (box,) = traffic.boxes([alpha], 10.0, start, goal)
    # At its place, as uncertain as at the horizon's end: sigma 0.05 + 3 s x 0.05 m/s.
    assert box.width_m == pytest.approx(2 * (0.2 + 0.2 + 2 * 0.2))
    assert traffic.boxes([alpha], 10.0, start, (2.3, 1.2)) == ()  # our goal is under it
    # We are 1.0 m from it (more than its body and ours, less than its grown disc and our
    # margin): the square is shrunk to leave us out of its margin.
    (shrunk,) = traffic.boxes([alpha], 10.0, (1.0, 1.0), goal)
    assert shrunk.x_m + shrunk.width_m == pytest.approx(2.0 + 1.0 - 0.25 - 0.01)
    assert traffic.boxes([alpha], 10.0, (1.7, 1.0), goal) == ()  # touching it: no square


def test_a_deadlock_counts_every_peer_at_its_place_and_widens_it() -> None:
    traffic = Traffic("bravo", MOVING, TRAFFIC)
    start, goal = (0.5, 1.0), (3.3, 3.3)
    (box,) = traffic.boxes([peer("alpha", 2.0, 0.0)], 10.0, start, goal)
    traffic.held_s = 0.0
    assert traffic.deadlocked(6.0)
    (wide,) = traffic.boxes([peer("alpha", 2.0, 0.3)], 10.0, start, goal)
    assert wide.width_m == pytest.approx(box.width_m + 2 * 0.2)


def test_a_conflict_sooner_than_imminent_holds() -> None:
    traffic = Traffic("bravo", MOVING, TRAFFIC)
    conflict = traffic.conflict(((0.0, 1.0), (3.0, 1.0)), 0.3, [peer("alpha", 1.0, -0.3)],
                                10.0)
    assert conflict is not None and traffic.imminent(conflict)
    assert traffic.conflict(((0.0, 1.0), (3.0, 1.0)), 0.3, [], 10.0) is None
    assert traffic.may_plan(10.0)
    traffic.planned_s = 9.5
    assert not traffic.may_plan(10.0)


def track(x: float, y: float, vx: float, vy: float = 0.0) -> MovingObstacle:
    return MovingObstacle("track:1", x, y, vx, vy, 0.15, 0.05, 10.0)


def test_a_drone_standing_in_a_track_s_way_steps_aside_into_free_room() -> None:
    traffic = Traffic("alpha", MOVING, TRAFFIC)
    at = (2.0, 1.0)
    coming = track(1.0, 1.0, 0.3)  # walking at it along y = 1 m: there in about 3 s
    anywhere: Callable[[Point, Point], bool] = lambda a, b: True  # noqa: E731
    place = traffic.step_aside(at, 0.3, [coming], 10.0, anywhere)
    assert place is not None and abs(place[1] - 1.0) >= 0.35  # off its line, not along it
    flown_there = flown((at, place), 0.3, MOVING)
    assert least_slack_m(flown_there, 10.0, [coming], MOVING) > least_slack_m(
        [at] * len(MOVING.offsets_s), 10.0, [coming], MOVING)
    # Only where `free` allows: with the side below a wall, it steps up.
    above = traffic.step_aside(at, 0.3, [coming], 10.0, lambda a, b: b[1] >= a[1])
    assert above is not None and above[1] > 1.3
    # Nothing coming at it, or nowhere to go: it stays.
    assert traffic.step_aside(at, 0.3, [track(1.0, 3.0, 0.3)], 10.0, anywhere) is None
    assert traffic.step_aside(at, 0.3, [coming], 10.0, lambda a, b: False) is None


def test_a_vehicle_coming_makes_no_one_step_aside() -> None:
    """Vehicles give way by the right-of-way rule; stepping aside is for what cannot see."""
    traffic = Traffic("bravo", MOVING, TRAFFIC)
    assert traffic.step_aside((2.0, 1.0), 0.3, [peer("alpha", 1.0, 0.3)], 10.0,
                              lambda a, b: True) is None


def test_a_drone_a_vehicle_is_already_too_close_to_steps_away_from_it() -> None:
    """Two vehicles holding closer than their discs and the margin allow (found in the
    swarm: 0.46 m apart for 20 s) do not stay so: each steps away."""
    traffic = Traffic("bravo", MOVING, TRAFFIC)
    at = (2.0, 1.0)
    alpha = MovingObstacle("peer:alpha", 1.55, 1.0, 0.0, 0.0, 0.2, 0.01, 10.0)  # 0.45 m off
    place = traffic.step_aside(at, 0.3, [alpha], 10.0, lambda a, b: True)
    assert place is not None and math.dist(place, (1.55, 1.0)) > math.dist(at, (1.55, 1.0))
    # Far enough apart, nothing to do.
    assert traffic.step_aside((2.5, 1.0), 0.3, [alpha], 10.0, lambda a, b: True) is None


def test_stepping_aside_never_goes_where_a_vehicle_is_predicted_to_leave() -> None:
    """A vehicle may stop where it is: the place it is predicted to leave counts as taken."""
    traffic = Traffic("bravo", MOVING, TRAFFIC)
    at = (2.0, 1.0)
    coming = track(3.5, 2.1, -0.24, -0.18)  # walking at us from the north-east
    leaving = MovingObstacle("peer:alpha", 1.1, 0.6, 0.0, -0.3, 0.2, 0.01, 10.0)  # going south
    place = traffic.step_aside(at, 0.3, [coming, leaving], 10.0, lambda a, b: True)
    assert place is not None
    needed = 0.2 + 0.2 + 0.25  # both bodies and the margin
    assert math.dist(place, (1.1, 0.6)) >= needed  # judged by its prediction alone: 0.41 m
