"""Capture-time stamps mapped onto the ground station's monotonic clock.

Cameras stamp frames on their own clocks: Unix time (mjpg-streamer's `X-Timestamp`) or the
vehicle's boot clock (MAVLink's time_boot_ms, the AR.Drone's PaVE timestamp). `StampClock`
maps either to the receiving loop's clock, or refuses an implausible stamp (None), so the
estimator pairs each pose fix with the telemetry of the moment the image was taken.
"""

from __future__ import annotations

import math
from collections import deque

UNIX_STAMP_MIN_S = 1.0e9  # larger stamps are Unix time (after 2001); smaller a boot clock


class StampClock:
    """Maps capture stamps to the ground station's monotonic clock.

    A Unix stamp maps through the wall clock. A boot-clock stamp maps through the offset
    learned from the vehicle's own timestamped messages (`observe`): the smallest
    (receive time - vehicle time) of the last `window` observations, the fastest trip, so
    the mapping is late by that one trip at most. A stamp that lands in the future or older
    than `max_age_s` is refused (None).
    """

    def __init__(self, *, max_age_s: float = 5.0, window: int = 100) -> None:
        self._max_age_s = max_age_s
        self._offsets: deque[float] = deque(maxlen=window)
        self._last_vehicle_s = -math.inf

    def observe(self, vehicle_s: float, local_s: float) -> None:
        """One message stamped `vehicle_s` on the vehicle clock arrived at `local_s`."""
        if vehicle_s < self._last_vehicle_s - 1.0:  # the vehicle rebooted: start again
            self._offsets.clear()
        self._last_vehicle_s = vehicle_s
        self._offsets.append(local_s - vehicle_s)

    def to_vehicle(self, local_s: float) -> float | None:
        """The inverse map for a boot-clock vehicle: our `local_s` on its clock (None until
        a timestamped message was observed)."""
        return local_s - min(self._offsets) if self._offsets else None

    def to_local(self, stamp_s: float, now_local_s: float, now_unix_s: float) -> float | None:
        if not math.isfinite(stamp_s):
            return None
        if stamp_s >= UNIX_STAMP_MIN_S:
            local_s = now_local_s - (now_unix_s - stamp_s)
        elif self._offsets:
            local_s = stamp_s + min(self._offsets)
        else:
            return None
        if not now_local_s - self._max_age_s <= local_s <= now_local_s + 0.05:
            return None
        return min(local_s, now_local_s)
