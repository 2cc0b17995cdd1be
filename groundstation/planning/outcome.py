"""How a planning run ended. The outcome is data: every one of them is a normal result.

- `reached`: the path ends within `goal_tolerance_m` of the goal, and only then.
- `collision`: the next step would come closer than the margin to an obstacle or wall (or
  the start already is); the path ends before it.
- `stall`: a local minimum or an oscillation: over `stall_window_steps` steps the remaining
  distance shrank by less than `stall_progress_m` (or less than half of itself, near the goal).
- `timeout`: still making progress after `max_steps` steps.
- `no_path`: no collision-free route exists (global layer), or the goal is not in free space
  or the input is not finite, so there is nothing to follow.
"""

from __future__ import annotations

from typing import Literal

Outcome = Literal["reached", "collision", "stall", "timeout", "no_path"]
OUTCOMES: tuple[Outcome, ...] = ("reached", "collision", "stall", "timeout", "no_path")
