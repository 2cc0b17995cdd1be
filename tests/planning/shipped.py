"""The scenario files shipped in configs/, by name."""

from __future__ import annotations

SCENARIOS = ["doorway", "fig6_goal_near_obstacles", "fig7_collinear", "fig9a_complex",
             "fig9b_complex", "fig10_partly_unknown", "fig14_room", "u_trap", "unsolvable"]
SOLVABLE = [name for name in SCENARIOS if name != "unsolvable"]
PARTLY_UNKNOWN = ["fig10_partly_unknown", "fig14_room"]
