"""A flight log played back into the live page (`groundstation replay LOG --view`).

`timeline` turns the log's records into the payloads the flight published on the bus, built
with the bus schema's own functions, so the page cannot tell a replay from a live flight:
the state of every tick (its tick figures counted over the ticks so far, as the flight
counted them), the path when it changed, the obstacle map when it changed (the scenario's
known boxes and the planner's margin from the header, as the flight sent them), the events,
and the emulator's true pose when the log has it. They are ordered by the log's time `t_s`;
the log's own order holds within one time (the truth, written after the flight, comes in
where it belongs).

`Playback` is the view server's source: from the first page that connects, it sends each
payload when its log time is due at the chosen speed (`due_s`); at max speed as fast as the
pages take them. A replay commands nothing: a page's command gets that as its error.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from groundstation.bus import schema
from groundstation.errors import InputError
from groundstation.flight.obstacle_map import Box
from groundstation.runtime.records import scenario_from_snapshot
from groundstation.runtime.tick_stats import TickStats

if TYPE_CHECKING:
    from groundstation.view.server import ViewServer

TRUTH_SCHEMA = "sim_bridge.truth/1"  # what the emulator publishes on sim/<vehicle>/truth
LINK_LOST = "link lost"  # the flight core's message of a `link` event when the link goes
NOT_COMMANDED = "a replay commands nothing (this page plays a flight log back)"


@dataclass(frozen=True, slots=True)
class Timed:
    """One payload of the flight, on its bus key, at its log time."""

    t_s: float
    key: str
    payload: dict[str, object]


def due_s(t_s: float, start_t_s: float, speed: float) -> float:
    """Wall seconds after the playback began when the payload of log time `t_s` is sent
    (the first at `start_t_s`); every one at once at infinite speed."""
    return (t_s - start_t_s) / speed


def timeline(records: Sequence[Mapping[str, Any]], where: str) -> list[Timed]:
    """The payloads of a flight log's records (the header first), in time order; an
    InputError naming `where` and the record when one cannot be played back."""
    header = records[0]
    try:
        payloads = _Payloads(header, where)
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{where}: the header cannot be played back: {exc!r}") from None
    played: list[Timed] = []
    for number, record in enumerate(records[1:], start=2):
        try:
            timed = payloads.of(record)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{where}: record {number} ({record.get('kind')}) cannot be "
                             f"played back: {exc!r}") from None
        if timed is not None:
            played.append(timed)
    played.sort(key=lambda timed: timed.t_s)  # stable: the log's order within one time
    return played


class _Payloads:
    """What the flight published for each record, given what came before it."""

    def __init__(self, header: Mapping[str, Any], where: str) -> None:
        self.vehicle = schema.check_vehicle_name(str(header["vehicle"]))
        self.unix_start_s = float(header["unix_time_s"])
        self.known = [Box(o.x_m, o.y_m, o.width_m, o.depth_m)
                      for o in scenario_from_snapshot(header["scenario"], where).known_obstacles]
        self.inflation_m = float(header["planner"]["safety_margin_m"])
        self.stats = TickStats()
        self.link_connected = True

    def of(self, record: Mapping[str, Any]) -> Timed | None:
        kind, t_s = record["kind"], float(record["t_s"])
        topic: schema.Topic
        if kind == "truth":
            return Timed(t_s, f"sim/{self.vehicle}/truth", {
                "schema": TRUTH_SCHEMA, "vehicle": self.vehicle, "t_s": t_s,
                **{name: record[name] for name in ("x_m", "y_m", "z_m", "yaw_rad")}})
        if kind == "tick":
            topic, payload = "state", self._state(record)
        elif kind == "path":
            topic, payload = "path", schema.path_payload(
                vehicle=self.vehicle, time_s=t_s, revision=record["revision"],
                reason=record["reason"], waypoints=[_point(p) for p in record["waypoints"]],
                goal=_point(record["goal"]))
        elif kind == "obstacles":
            topic, payload = "obstacles", schema.obstacles_payload(
                vehicle=self.vehicle, time_s=t_s, revision=record["revision"],
                inflation_m=self.inflation_m, known=self.known,
                sensed=[Box(**box) for box in record["sensed"]])
        elif kind == "event":
            if record["event"] == "link":
                self.link_connected = record["message"] != LINK_LOST
            topic, payload = "events", schema.event_payload(
                vehicle=self.vehicle, time_s=t_s, unix_time_s=self.unix_start_s + t_s,
                kind=record["event"], message=record["message"], details=record["details"])
        else:
            return None  # the header, the end, the scores: nothing the flight published
        return Timed(t_s, schema.topic_key(self.vehicle, topic), payload)

    def _state(self, tick: Mapping[str, Any]) -> dict[str, object]:
        timing = tick["timing"]
        self.stats.add(timing["compute_ms"], timing["latency_ms"],
                       overruns=int(bool(timing["overrun"])))
        estimate, sample = tick["estimate"] or {}, tick["telemetry"] or {}
        follower = tick["follower"]
        goal = _point(tick["goal"])
        x_m, y_m = _number(estimate, "x_m"), _number(estimate, "y_m")
        return schema.state_payload(schema.StateReport(
            vehicle=self.vehicle, time_s=float(tick["t_s"]),
            unix_time_s=self.unix_start_s + float(tick["t_s"]), phase=str(tick["phase"]),
            x_m=x_m, y_m=y_m, z_m=_number(sample, "altitude_m"),
            yaw_rad=_number(estimate, "yaw_rad"), vx_mps=_number(estimate, "vx_mps"),
            vy_mps=_number(estimate, "vy_mps"), vz_mps=_number(sample, "vz_mps"),
            sigma_m=_number(estimate, "sigma_m"), fix_age_s=_number(estimate, "fix_age_s"),
            fresh=bool(estimate.get("fresh", False)), battery_pct=sample.get("battery_pct"),
            path_error_m=None if follower is None else follower["path_error_m"],
            distance_to_goal_m=math.hypot(x_m - goal[0], y_m - goal[1]), goal=goal,
            link_connected=self.link_connected, tick=self.stats.figures()))


def _point(xy: Sequence[float]) -> tuple[float, float]:
    x, y = xy
    return float(x), float(y)


def _number(values: Mapping[str, Any], name: str) -> float:
    """A logged number; NaN where the log has none (no estimate yet, NaN written as null),
    which the state payload publishes as null, as the flight did."""
    value = values.get(name)
    return math.nan if value is None else float(value)


class Playback:
    """A flight's payloads, sent to the view server's pages at `speed` (a `PayloadSource`)."""

    def __init__(self, items: Sequence[Timed], speed: float) -> None:
        self._items = list(items)
        self._speed = speed
        self._task: asyncio.Task[None] | None = None
        self.finished = asyncio.Event()  # every payload sent
        self.played = 0

    async def start(self, pages: ViewServer) -> None:
        self._task = asyncio.create_task(self._play(pages), name="playback")

    async def _play(self, pages: ViewServer) -> None:
        await pages.page_opened.wait()  # a flight played to nobody would be missed
        loop = asyncio.get_running_loop()
        began_s = loop.time()
        start_t_s = self._items[0].t_s if self._items else 0.0
        for item in self._items:
            if math.isinf(self._speed):
                await pages.keep_up()
            else:  # against the start, not the previous one: no drift over a long flight
                await asyncio.sleep(max(0.0, began_s + due_s(item.t_s, start_t_s, self._speed)
                                        - loop.time()))
            pages.forward(item.key, item.payload)
            self.played += 1
        self.finished.set()

    async def command(self, vehicle: str, kind: schema.CommandKind,
                      coordinates: Sequence[float]) -> dict[str, Any]:
        raise InputError(NOT_COMMANDED)

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
