"""`Fix`: what the localization read from one camera frame, a value with no behaviour.

Kept apart from `localizer.py` (OpenCV) so the flight core and the runtime can carry fixes
without loading the detector.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Fix:
    """One frame's localization: the drone in the room frame and how much to trust it."""

    x_m: float
    y_m: float
    yaw_rad: float
    altitude_m: float
    """The altitude used: the one given, or the one read from the tiles' apparent size."""
    quality: float
    """0..1: contrast certainty x geometric consistency x altitude agreement."""
    tile: tuple[int, int]
    """The code of the accepted tile nearest to the drone."""
    tiles_seen: int
    """Tiles read and accepted in this frame."""
