"""Faults to inject into a lockstep flight, each from a moment the test chooses.

`Fault` opens a window of virtual time, started from a tick callback (for instance one
second into the `follow` phase). `SpoiledLink` wraps the emulator's real loopback link and
passes everything through except what a window spoils: camera frames dropped (tiles hidden)
or telemetry values turned into NaN. `spoiled_fixes` wraps the real localization to return
NaN or shifted fixes during a window.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import AsyncIterator, Mapping
from types import TracebackType
from typing import Self

from groundstation.link.loopback import LoopbackLink
from groundstation.localization.fix import Fix
from groundstation.ports import Clock
from groundstation.runtime.flight_loop import Localize, TickView
from groundstation.types import CameraFrame, Command, RangeReading, Telemetry
from sim_bridge.inprocess_link import LockstepEmulator


class Fault:
    """A window [start, start + duration) of the emulator's clock, opened once."""

    def __init__(self, *, phase: str = "follow", after_s: float = 1.0,
                 duration_s: float = math.inf) -> None:
        self.clock: Clock | None = None  # the emulator's, from the first tick on
        self.phase = phase
        self.after_s = after_s
        self.duration_s = duration_s
        self.start_s: float | None = None  # absolute, on `clock`
        self.start_t_s: float | None = None  # since the flight started (log time)
        self._phase_seen_s: float | None = None

    def watch(self, view: TickView, emulator: LockstepEmulator) -> None:
        """A tick callback: open the window `after_s` into the first `phase`."""
        self.clock = emulator.clock
        if self._phase_seen_s is None and view.phase == self.phase:
            self._phase_seen_s = view.t_s
        if (self.start_s is None and self._phase_seen_s is not None
                and view.t_s >= self._phase_seen_s + self.after_s):
            self.start_s = self.clock.now_s()
            self.start_t_s = view.t_s

    def active(self) -> bool:
        if self.clock is None or self.start_s is None:
            return False
        return self.start_s <= self.clock.now_s() < self.start_s + self.duration_s


class SpoiledLink:
    """The emulator's link, with frames hidden and / or telemetry made NaN in windows."""

    def __init__(self, inner: LoopbackLink, *, hide_frames: Fault | None = None,
                 nan_telemetry: Fault | None = None) -> None:
        self.inner = inner
        self.hide_frames = hide_frames
        self.nan_telemetry = nan_telemetry
        self.frames_hidden = 0
        self.telemetry_spoiled = 0

    async def __aenter__(self) -> Self:
        await self.inner.__aenter__()
        return self

    async def __aexit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                        tb: TracebackType | None) -> None:
        await self.inner.__aexit__(exc_type, exc, tb)

    async def telemetry(self) -> AsyncIterator[Telemetry]:
        async for sample in self.inner.telemetry():
            if self.nan_telemetry is not None and self.nan_telemetry.active():
                self.telemetry_spoiled += 1
                sample = dataclasses.replace(sample, altitude_m=math.nan, vx_body_mps=math.nan,
                                             yaw_rad=math.inf)
            yield sample

    async def frames(self) -> AsyncIterator[CameraFrame]:
        async for frame in self.inner.frames():
            if self.hide_frames is not None and self.hide_frames.active():
                self.frames_hidden += 1
                continue
            yield frame

    def ranges(self) -> AsyncIterator[RangeReading]:
        return self.inner.ranges()

    def send_command(self, cmd: Command) -> None:
        self.inner.send_command(cmd)

    async def takeoff(self, *, timeout: float) -> None:
        await self.inner.takeoff(timeout=timeout)

    async def land(self, *, timeout: float) -> None:
        await self.inner.land(timeout=timeout)

    async def emergency(self, *, timeout: float) -> None:
        await self.inner.emergency(timeout=timeout)

    @property
    def connected(self) -> bool:
        return self.inner.connected

    @property
    def counters(self) -> Mapping[str, int]:
        return self.inner.counters


def spoiled_fixes(localize: Localize, fault: Fault, *, shift_x_m: float | None = None,
                  ) -> Localize:
    """The real localization, with every fix in the window made NaN (or shifted along x)."""

    def locate(frame: CameraFrame, telemetry: Telemetry | None) -> Fix | None:
        fix = localize(frame, telemetry)
        if fix is None or not fault.active():
            return fix
        if shift_x_m is not None:
            return dataclasses.replace(fix, x_m=fix.x_m + shift_x_m)
        return dataclasses.replace(fix, x_m=math.nan, yaw_rad=math.nan)

    return locate
