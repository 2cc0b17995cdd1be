"""Peers' `state` and `path` checked before the flight core sees them (bus/peers.py)."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import pytest

from groundstation.bus import schema
from groundstation.bus.peers import (
    DEFAULT_BODY_RADIUS_M,
    MAX_PEERS,
    MAX_WAITING_REJECTIONS,
    PeerMailbox,
    PeerParser,
)
from groundstation.flight.moving import MovingObstacle, PeerObservation
from groundstation.scenario import Room
from tests.bus.test_schema import report

ROOM = Room(x_min_m=0.0, x_max_m=3.5, y_min_m=0.0, y_max_m=3.5)


def state(vehicle: str = "b", time_s: float = 1.0, x_m: float = 1.0, y_m: float = 1.0,
          **changes: object) -> dict[str, object]:
    """A peer's state as the ground station publishes it (the same builder), through JSON."""
    payload = schema.state_payload(report(vehicle=vehicle, time_s=time_s, x_m=x_m, y_m=y_m,
                                          vx_mps=0.1, vy_mps=0.0, body_radius_m=0.2,
                                          **changes))
    decoded: dict[str, object] = json.loads(schema.to_json(payload))
    return decoded


def path(vehicle: str = "b",
         waypoints: Sequence[tuple[float, float]] = ((3.0, 1.0), (2.0, 1.0), (1.0, 2.0)),
         ) -> dict[str, object]:
    payload = schema.path_payload(vehicle=vehicle, time_s=0.5, revision=1, reason="plan",
                                  waypoints=waypoints, goal=(1.0, 2.0))
    decoded: dict[str, object] = json.loads(schema.to_json(payload))
    return decoded


def accepted(verdict: PeerObservation | str) -> PeerObservation:
    assert isinstance(verdict, PeerObservation), verdict
    return verdict


def test_a_good_state_becomes_an_observation_with_its_radius_and_the_path_ahead() -> None:
    parser = PeerParser("a", ROOM)
    assert parser.path(path()) is None
    seen = accepted(parser.state(state(x_m=2.5, y_m=1.05), received_s=7.0))
    assert (seen.vehicle, seen.phase, seen.received_s) == ("b", "follow", 7.0)
    assert (seen.x_m, seen.y_m, seen.vx_mps, seen.radius_m, seen.sigma_m) == (
        2.5, 1.05, 0.1, 0.2, 0.02)
    assert seen.path == ((2.0, 1.0), (1.0, 2.0))  # the first waypoint is behind it


def test_the_path_ahead_shrinks_as_the_peer_flies_it() -> None:
    parser = PeerParser("a", ROOM)
    parser.path(path())
    assert accepted(parser.state(state(time_s=1.0, x_m=1.6, y_m=1.4), 0.0)).path == ((1.0, 2.0),)


def test_a_peer_that_does_not_say_its_radius_or_sigma_gets_the_defaults() -> None:
    payload = state()
    del payload["body_radius_m"]
    payload["estimate"] = {"fresh": True}
    seen = accepted(PeerParser("a", ROOM).state(payload, 0.0))
    assert seen.radius_m == DEFAULT_BODY_RADIUS_M and seen.sigma_m > 0


@pytest.mark.parametrize(("changes", "field"), [
    ({"x_m": math.nan}, "pose.x_m is null"),
    ({"vy_mps": math.inf}, "velocity.vy_mps is null"),
    ({"sigma_m": -1.0}, "estimate.sigma_m is -1"),
    ({"body_radius_m": 7.0}, "body_radius_m is 7"),
    ({"x_m": 5.0}, "outside the room by 1.50 m"),
    ({"y_m": -0.6}, "outside the room by 0.60 m"),
    ({"vx_mps": 4.0}, "velocity 4.00 m/s is impossible"),
])
def test_a_bad_state_is_rejected_naming_the_peer_and_the_field(changes: dict[str, object],
                                                              field: str) -> None:
    values: dict[str, object] = {"vehicle": "b", "time_s": 1.0, "x_m": 1.0, "y_m": 1.0,
                                 "vx_mps": 0.1, "vy_mps": 0.0, "body_radius_m": 0.2, **changes}
    payload = json.loads(schema.to_json(schema.state_payload(report(**values))))
    verdict = PeerParser("a", ROOM).state(payload, 0.0)
    assert isinstance(verdict, str) and verdict.startswith("peer 'b' state: ")
    assert field in verdict


def test_a_peer_on_the_ground_without_a_pose_is_neither_seen_nor_rejected() -> None:
    parser = PeerParser("a", ROOM)
    waiting = json.loads(schema.to_json(schema.state_payload(report(
        vehicle="b", phase="checks", x_m=math.nan, y_m=math.nan))))
    assert parser.state(waiting, 0.0) is None
    flying = {**waiting, "phase": "follow"}  # in the air, an unknown pose is reported
    verdict = parser.state(flying, 0.1)
    assert isinstance(verdict, str) and "pose.x_m is null" in verdict


def test_a_missing_pose_is_rejected() -> None:
    payload = state()
    del payload["pose"]
    assert PeerParser("a", ROOM).state(payload, 0.0) == (
        "peer 'b' state: pose.x_m is missing: a finite number needed")


def test_just_outside_the_wall_within_the_margin_is_accepted() -> None:
    accepted(PeerParser("a", ROOM).state(state(x_m=3.9), 0.0))


def test_a_teleport_is_rejected_and_the_last_good_state_stays_the_reference() -> None:
    parser = PeerParser("a", ROOM)
    accepted(parser.state(state(time_s=1.0, x_m=0.5), 0.0))
    verdict = parser.state(state(time_s=1.1, x_m=3.0), 0.1)
    assert isinstance(verdict, str) and "peer 'b' state: pose jumped 2.50 m in 0.10 s" in verdict
    # Still far from 0.5 m a tick later: still a teleport.
    assert isinstance(parser.state(state(time_s=1.2, x_m=3.0), 0.2), str)
    # One second later 2.5 m is within 3 m/s: the peer really is there now.
    accepted(parser.state(state(time_s=2.1, x_m=3.0), 1.1))


def test_the_jump_is_timed_by_the_peers_own_clock_not_the_arrivals() -> None:
    parser = PeerParser("a", ROOM)
    accepted(parser.state(state(time_s=1.0, x_m=0.5), 0.0))
    # Held up on the network: 1 s of flight arrives 10 ms after the last state.
    accepted(parser.state(state(time_s=2.0, x_m=2.0), 0.01))


def test_a_restarted_peer_is_timed_by_the_arrivals() -> None:
    parser = PeerParser("a", ROOM)
    accepted(parser.state(state(time_s=30.0, x_m=0.5), 0.0))
    accepted(parser.state(state(time_s=0.1, x_m=2.0), 1.0))  # its clock went back: 1 s passed
    assert isinstance(parser.state(state(time_s=0.0, x_m=0.5), 1.05), str)


def test_our_own_name_from_another_ground_station_is_reported() -> None:
    verdict = PeerParser("b", ROOM).state(state(vehicle="b"), 0.0)
    assert verdict == ("peer 'b' state: another ground station publishes under this vehicle's "
                       "own name")


@pytest.mark.parametrize(("payload", "reason"), [
    ({**path(), "schema": "groundstation.path/2"}, "schema is 'groundstation.path/2'"),
    (path(waypoints=()), "waypoints: a list of 1 to"),
    ({**path(), "waypoints": [[1.0, None]]}, "waypoints[0] is [1.0, None]"),
    (path(waypoints=((1.0, 1.0), (9.0, 1.0))), "waypoints[1] is outside the room by 5.50 m"),
    ({**path(), "vehicle": "no/slash"}, "path from an unnamed vehicle"),
])
def test_a_bad_path_is_rejected(payload: dict[str, object], reason: str) -> None:
    verdict = PeerParser("a", ROOM).path(payload)
    assert verdict is not None and reason in verdict


def mailbox(now_s: list[float]) -> PeerMailbox:
    return PeerMailbox("a", ROOM, clock=lambda: now_s[0])


def test_the_mailbox_keeps_the_newest_state_of_each_peer_and_restamps_it() -> None:
    now = [0.0]
    box = mailbox(now)
    for i in range(3):
        now[0] = 0.1 * i
        box.offer("groundstation/b/state", schema.to_json(state(time_s=1.0 + 0.1 * i,
                                                                x_m=1.0 + 0.01 * i)))
    box.offer("groundstation/c/state", schema.to_json(state(vehicle="c")))
    box.offer("groundstation/a/state", schema.to_json(state(vehicle="a")))  # our own: ignored
    seen, rejected = box.poll(42.0)
    assert rejected == ()
    assert sorted((o.vehicle, o.x_m, o.received_s) for o in seen) == [
        ("b", 1.02, 42.0), ("c", 1.0, 42.0)]
    assert box.poll(43.0) == ((), ())  # a silent peer: nothing new, nothing forgotten here


def test_the_mailbox_reports_each_bad_payload() -> None:
    box = mailbox([0.0])
    box.offer("groundstation/b/state", b'{"schema": "groundstation.state/1", "x": NaN}')
    box.offer("groundstation/b/state", schema.to_json(state(vehicle="c")))
    box.offer("groundstation/b/path", schema.to_json(path(waypoints=((9.0, 9.0),))))
    seen, rejected = box.poll(0.0)
    assert seen == ()
    assert rejected == ("peer 'b' state: payload is not JSON: NaN is not allowed",
                        "peer 'b' state: 'vehicle' is 'c', not the key's 'b'",
                        "peer 'b' path: waypoints[0] is outside the room by 5.50 m")


def test_the_mailbox_is_bounded() -> None:
    box = mailbox([0.0])
    for i in range(MAX_PEERS + 5):
        name = f"v{i}"
        box.offer(f"groundstation/{name}/state", schema.to_json(state(vehicle=name)))
    for _ in range(MAX_WAITING_REJECTIONS + 10):
        box.offer("groundstation/b/state", b"not json")
    seen, rejected = box.poll(0.0)
    assert len(seen) == MAX_PEERS
    assert len(rejected) == MAX_WAITING_REJECTIONS + 1
    assert rejected[-1] == f"and {5 + 10} more peer payload(s) rejected"


def test_the_moving_payload_carries_each_tracked_object_and_its_prediction() -> None:
    peer = MovingObstacle(key="peer:b", x_m=2.4, y_m=1.75, vx_mps=-0.3, vy_mps=0.0,
                          radius_m=0.2, sigma_m=math.nan, seen_s=9.5, intent=((0.5, 1.75),))
    payload = json.loads(schema.to_json(schema.moving_payload(
        vehicle="a", time_s=10.0, now_s=10.0, tracked=[(peer, [(0.0, 2.25, 1.75, 0.3),
                                                   (3.0, 1.35, 1.75, 0.5)])])))
    assert payload["schema"] == "groundstation.moving/1" and payload["vehicle"] == "a"
    (seen,) = payload["objects"]
    assert (seen["key"], seen["kind"], seen["age_s"], seen["sigma_m"]) == (
        "peer:b", "peer", 0.5, None)
    assert seen["intent"] == [[0.5, 1.75]]
    assert seen["prediction"][-1] == {"ahead_s": 3.0, "x_m": 1.35, "y_m": 1.75, "radius_m": 0.5}
