"""`TokenBucket`: at most `rate_hz` commands a second on average, `burst` at once.

Thread-safe, because zenoh answers queries on its own threads: the bucket is drawn there,
before anything reaches the event loop, so a flood never queues work for the control tick.
"""

from __future__ import annotations

import threading


class TokenBucket:
    def __init__(self, rate_hz: float, burst: int, now_s: float) -> None:
        self._rate_hz = rate_hz
        self._burst = float(burst)
        self._tokens = float(burst)
        self._at_s = now_s
        self._lock = threading.Lock()

    def take(self, now_s: float) -> bool:
        """Spend one token at `now_s` (a monotonic clock); False when there is none."""
        with self._lock:
            elapsed_s = max(0.0, now_s - self._at_s)
            self._tokens = min(self._burst, self._tokens + elapsed_s * self._rate_hz)
            self._at_s = now_s
            if self._tokens < 1.0:
                return False
            self._tokens -= 1.0
            return True
