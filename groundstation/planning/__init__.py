"""Path planning core (section IV of the paper): pure numpy, no I/O, no clock.

One algorithm per module (importing the package imports none of them):
- `params`: `PlannerParams`, the methods `pfm`, `mpfm`, `mpfm+global`.
- `geometry`: exact distances between points, segments and boxes.
- `obstacle_model`: safety margins, point-obstacle decomposition, walls (`Workspace`).
- `pfm`: conventional potential field, eqs. (3)-(4). `mpfm`: the modified field, eqs. (5)-(6).
- `field_follower`: the step rule and the outcomes (`outcome`).
- `global_route` and `route_tracker`: the global layer and the intermediate goals it supplies;
  `route_repair`: re-plans that repair the previous plan's search after new obstacles.
- `planner`: `plan_path`, one plan over the known obstacles.
- `replanning`: `navigate` (Fig. 8: sense, re-plan from here) and `path_blocked`.
- `scenario_navigation`: `navigate_scenario`, a scenario's whole mission planned offline.
"""
