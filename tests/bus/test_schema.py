"""The bus payloads: builders and command validation."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import pytest

from groundstation.bus import schema
from groundstation.errors import InputError
from groundstation.types import OperatorAbort, OperatorGoal, OperatorKill, OperatorLand

TICK = schema.TickFigures(count=150, overruns=1, compute_ms_p50=2.5, compute_ms_p99=8.25,
                          latency_ms_p99=None)


def report(**changes: object) -> schema.StateReport:
    values: dict[str, object] = dict(
        vehicle="drone1", time_s=10.0, unix_time_s=1.7e9, phase="follow", x_m=1.0, y_m=2.0,
        z_m=1.2, yaw_rad=0.5, vx_mps=0.1, vy_mps=-0.1, vz_mps=0.0, sigma_m=0.02, fix_age_s=0.05,
        fresh=True, battery_pct=81.0, path_error_m=0.03, distance_to_goal_m=1.5,
        goal=(3.0, 2.5), link_connected=True, tick=TICK)
    values.update(changes)
    return schema.StateReport(**values)  # type: ignore[arg-type]


def test_state_payload_round_trips_through_json() -> None:
    payload = json.loads(schema.to_json(schema.state_payload(report())))
    assert payload["schema"] == "groundstation.state/1"
    assert payload["pose"] == {"x_m": 1.0, "y_m": 2.0, "z_m": 1.2, "yaw_rad": 0.5}
    assert payload["path"]["goal"] == {"x_m": 3.0, "y_m": 2.5}
    assert payload["tick"]["latency_ms_p99"] is None
    assert payload["estimate"]["fresh"] is True


def test_non_finite_numbers_are_published_as_null() -> None:
    payload = json.loads(schema.to_json(schema.state_payload(
        report(x_m=math.nan, battery_pct=None, path_error_m=math.inf, goal=None))))
    assert payload["pose"]["x_m"] is None and payload["battery_pct"] is None
    assert payload["path"] == {"error_m": None, "distance_to_goal_m": 1.5, "goal": None}


def test_to_json_refuses_a_raw_nan() -> None:
    with pytest.raises(ValueError):
        schema.to_json({"x": math.nan})


@dataclass
class Box:
    x_m: float
    y_m: float
    width_m: float
    depth_m: float


def test_path_obstacles_and_events_carry_their_schema() -> None:
    path = schema.path_payload(vehicle="d", time_s=1.0, revision=2, reason="replan",
                               waypoints=[(0.0, 0.0), (0.5, 0.25)], goal=(1.0, 1.0))
    assert path["schema"] == "groundstation.path/1" and path["waypoints"] == [[0, 0], [0.5, 0.25]]
    obstacles = schema.obstacles_payload(vehicle="d", time_s=1.0, revision=1, inflation_m=0.2,
                                         known=[Box(1, 1, 0.5, 0.5)], sensed=[])
    assert obstacles["known"] == [{"x_m": 1, "y_m": 1, "width_m": 0.5, "depth_m": 0.5}]
    event = schema.event_payload(vehicle="d", time_s=1.0, unix_time_s=2.0, kind="failsafe",
                                 message="stale localization: hold", details={"age_s": 0.2})
    assert json.loads(schema.to_json(event))["details"] == {"age_s": 0.2}


def test_keys() -> None:
    assert schema.topic_key("drone-1", "state") == "groundstation/drone-1/state"
    assert schema.command_key("drone-1", "abort") == "groundstation/drone-1/cmd/abort"
    for bad in ("", "a/b", "*", "x" * 65, "-lead", "a b", "$x"):
        with pytest.raises(InputError, match="vehicle name"):
            schema.topic_key(bad, "state")


GOAL = b'{"schema": "groundstation.cmd.goal/1", "x_m": 3, "y_m": 2.5, "request_id": "r1"}'


def test_valid_commands() -> None:
    assert schema.parse_command("goal", "d", GOAL) == OperatorGoal("d", 3.0, 2.5, "r1")
    assert schema.parse_command("land", "d", None) == OperatorLand("d")
    assert schema.parse_command("abort", "d", b"") == OperatorAbort("d")
    assert schema.parse_command("abort", "d", b'{"schema": "groundstation.cmd.abort/1"}') == \
        OperatorAbort("d")


@pytest.mark.parametrize(("kind", "payload", "reason"), [
    ("goal", None, "a goal needs a payload"),
    ("goal", b"x_m=3", "not JSON"),
    ("goal", b"\xff\xfe", "not UTF-8"),
    ("goal", b"[1, 2]", "must be a JSON object, got list"),
    ("goal", b'{"x_m": 1, "y_m": 2}', "'schema' must be 'groundstation.cmd.goal/1', got None"),
    ("goal", b'{"schema": "groundstation.cmd.goal/2", "x_m": 1, "y_m": 2}', "got 'groundstation"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "x": 1, "y_m": 2}', "unknown field(s) 'x'"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "y_m": 2}', "missing field 'x_m'"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "x_m": "3", "y_m": 2}', "must be a number"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "x_m": true, "y_m": 2}', "must be a number"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "x_m": NaN, "y_m": 2}', "NaN is not allowed"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "x_m": 1e400, "y_m": 2}', "finite"),
    ("goal", b'{"schema": "groundstation.cmd.goal/1", "x_m": 1, "y_m": 2, "request_id": 7}',
     "'request_id' must be a string"),
    ("land", b'{"schema": "groundstation.cmd.goal/1"}', "'groundstation.cmd.land/1'"),
    ("abort", b'{"schema": "groundstation.cmd.abort/1", "now": true}', "unknown field(s) 'now'"),
    ("goal", b" " * 5000, "at most 4096"),
    ("goal", b"[" * 4000, "nests deeper than 4"),  # was a RecursionError, no reply
    ("goal", b'{"a": ' * 500 + b"1" + b"}" * 500, "nests deeper than 4"),
    ("kill", b'{"schema": "groundstation.cmd.kill/1"}', '"confirm": "kill"'),
    ("kill", b'{"schema": "groundstation.cmd.kill/1", "confirm": true}', '"confirm": "kill"'),
])
def test_bad_commands_are_refused_with_the_reason(kind: schema.CommandKind,
                                                  payload: bytes | None, reason: str) -> None:
    verdict = schema.parse_command(kind, "d", payload)
    assert isinstance(verdict, schema.Rejection)
    assert reason in verdict.reason


def test_brackets_inside_strings_do_not_count_as_nesting() -> None:
    payload = (b'{"schema": "groundstation.cmd.goal/1", "x_m": 1, "y_m": 2, '
               b'"request_id": "[[[[[[\\"[["}')
    assert schema.parse_command("goal", "d", payload) == OperatorGoal("d", 1.0, 2.0, '[[[[[["[[')
    confirmed = b'{"schema": "groundstation.cmd.kill/1", "confirm": "kill", "request_id": "k"}'
    assert schema.parse_command("kill", "d", confirmed) == OperatorKill("d", "k")


def test_a_rejection_keeps_the_request_id_when_it_could_read_it() -> None:
    verdict = schema.parse_command("goal", "d", b'{"schema": "x", "request_id": "r9"}')
    assert isinstance(verdict, schema.Rejection) and verdict.request_id == "r9"
