"""A scenario's mission planned and flown in simulation, sensing and re-planning as in
Fig. 8: `planning.replanning.navigate` on the scenario's room, obstacles and sensing range.

Kept out of `groundstation.scenario` (a value) so loading a scenario runs no planner.
"""

from __future__ import annotations

from groundstation.planning.params import Method
from groundstation.planning.replanning import Navigation, navigate
from groundstation.scenario import Scenario


def navigate_scenario(scenario: Scenario, method: Method | None = None) -> Navigation:
    """Fig. 8 on `scenario`, with `method` or the scenario planner's own."""
    return navigate(scenario.room, scenario.known_obstacles, scenario.unknown_obstacles,
                    scenario.mission.start, scenario.mission.goal, scenario.planner,
                    scenario.sensing.range_m, method)
