"""Vehicle-side link failsafes, as the real autopilots have them.

- Stick: no MANUAL_CONTROL for `stick_timeout_s` (1 s) -> the held command is replaced by zero
  inputs (hover) until a fresh one arrives; the drone never keeps flying an old command.
- Ground station: no GCS HEARTBEAT for `heartbeat_timeout_s` (5 s, ArduCopter's
  FS_GCS_TIMEOUT) -> land. Like ArduPilot, the timer runs only once a GCS heartbeat has been
  seen, so a vehicle flown by a script that sends none is not forced down.

The watchdog only keeps times and reports transitions; the drone decides what each means.
"""

from __future__ import annotations

import enum

from sim_bridge.config import FailsafeParams


class LinkEvent(enum.Enum):
    STICK_LOST = "stick_lost"
    STICK_REGAINED = "stick_regained"
    GCS_LOST = "gcs_lost"
    GCS_REGAINED = "gcs_regained"


class LinkWatchdog:
    """Times of the last stick command and GCS heartbeat, and the failsafe state."""

    def __init__(self, params: FailsafeParams) -> None:
        self._params = params
        self._last_stick_s: float | None = None
        self._last_heartbeat_s: float | None = None
        self.stick_lost = True  # nothing received yet: zero inputs
        self.gcs_lost = False
        self._stick_loss_reported = False

    def note_stick(self, t_s: float) -> None:
        self._last_stick_s = t_s

    def note_heartbeat(self, t_s: float) -> None:
        self._last_heartbeat_s = t_s

    def update(self, t_s: float) -> list[LinkEvent]:
        """Re-evaluate at time t_s; the transitions since the last call.

        The first stick command ever is not a regained link: a loss is reported only after
        commands had been flowing, and a regain only after a reported loss.
        """
        events: list[LinkEvent] = []
        p = self._params
        stick_fresh = self._last_stick_s is not None and (
            not p.stick_enabled or t_s - self._last_stick_s <= p.stick_timeout_s
        )
        if stick_fresh and self.stick_lost:
            self.stick_lost = False
            if self._stick_loss_reported:
                events.append(LinkEvent.STICK_REGAINED)
                self._stick_loss_reported = False
        elif not stick_fresh and not self.stick_lost:
            self.stick_lost = True
            self._stick_loss_reported = True
            events.append(LinkEvent.STICK_LOST)
        gcs_stale = (
            p.heartbeat_enabled
            and self._last_heartbeat_s is not None
            and t_s - self._last_heartbeat_s > p.heartbeat_timeout_s
        )
        if gcs_stale != self.gcs_lost:
            self.gcs_lost = gcs_stale
            events.append(LinkEvent.GCS_LOST if gcs_stale else LinkEvent.GCS_REGAINED)
        return events
