"""Path planning core (section IV of the paper): pure numpy, no I/O, no clock.

One algorithm per module:
- `params`: `PlannerParams`, the methods `pfm`, `mpfm`, `mpfm+global`.
- `geometry`: exact distances between points, segments and boxes.
- `obstacle_model`: safety margins, point-obstacle decomposition, walls (`Workspace`).
- `pfm`: conventional potential field, eqs. (3)-(4). `mpfm`: the modified field, eqs. (5)-(6).
- `field_follower`: the step rule and the outcomes (`outcome`).
- `global_route` and `route_tracker`: the global layer and the intermediate goals it supplies.
- `planner`: `plan_path`, one plan over the known obstacles.
- `replanning`: `navigate` (Fig. 8: sense, re-plan from here) and `path_blocked`.
"""

from groundstation.planning.outcome import OUTCOMES, Outcome
from groundstation.planning.params import METHODS, Method, PlannerParams
from groundstation.planning.planner import PlanResult, plan_path
from groundstation.planning.replanning import Navigation, navigate, path_blocked

__all__ = ["METHODS", "OUTCOMES", "Method", "Navigation", "Outcome", "PlanResult",
           "PlannerParams", "navigate", "path_blocked", "plan_path"]
