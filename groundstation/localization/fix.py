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
    tiles_read: tuple[tuple[int, int], ...]
    """The codes of the tiles read and accepted in this frame, the nearest to the drone first."""

    def __post_init__(self) -> None:
        if not self.tiles_read:
            raise ValueError("a fix reads at least one tile: tiles_read is empty")

    @property
    def tile(self) -> tuple[int, int]:
        """The code of the accepted tile nearest to the drone."""
        return self.tiles_read[0]

    @property
    def tiles_seen(self) -> int:
        """Tiles read and accepted in this frame."""
        return len(self.tiles_read)
