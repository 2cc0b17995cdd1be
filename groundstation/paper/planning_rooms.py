"""Figs. 6, 7, 9 and 10: the planner in the paper's rooms, each method beside the others.

Fig. 6 and Fig. 7 put conventional PFM beside MPFM (and, on Fig. 7, MPFM with the global
layer: with start, obstacle and goal exactly on one line MPFM alone stalls too, since the
repulsion is exactly opposite the attraction and d(q, q_goal) is not small there). Fig. 10
shows the first plan over the known obstacles, the unknown ones it would hit, and the run
that senses them and re-plans (Fig. 8).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.patches import Rectangle

from groundstation.paper.claims import Claim, Section
from groundstation.paper.figures import new_figure
from groundstation.paper.rooms import load_room
from groundstation.planning.params import Method
from groundstation.planning.replanning import Navigation, path_blocked
from groundstation.planning.scenario_navigation import navigate_scenario
from groundstation.plots.room import PathLayer, draw_room, save_figure
from groundstation.scenario import Scenario

PANEL_IN = 5.0  # inches per room panel


def _side_by_side(out: Path, name: str, scenario: Scenario,
                  methods: Sequence[Method]) -> dict[Method, Navigation]:
    fig = new_figure(PANEL_IN * len(methods), PANEL_IN + 0.6)
    runs = {}
    for ax, method in zip(fig.subplots(1, len(methods), squeeze=False)[0], methods, strict=True):
        run = runs[method] = navigate_scenario(scenario, method)
        draw_room(ax, scenario, paths=[PathLayer(run.path, "designed", "path")],
                  title=f"{method}: {run.outcome}")
    save_figure(fig, out / name, dpi=100, format="png")
    return runs


def fig6(out: Path) -> Section:
    name = "fig6_goal_near_obstacles.png"
    runs = _side_by_side(out, name, load_room("fig6_goal_near_obstacles"), ("pfm", "mpfm"))
    pfm, mpfm = runs["pfm"], runs["mpfm"]
    return Section((name,), (
        Claim("fig6_pfm_fails", "conventional PFM does not reach a goal close to obstacles",
              name, f"PFM: {pfm.outcome} ({pfm.reason})", pfm.outcome == "stall"),
        Claim("fig6_mpfm_reaches", "MPFM reaches that goal", name,
              f"MPFM: {mpfm.outcome}, {mpfm.path_length_m:.2f} m", mpfm.reached),
    ))


def fig7(out: Path) -> Section:
    name = "fig7_collinear.png"
    runs = _side_by_side(out, name, load_room("fig7_collinear"), ("pfm", "mpfm", "mpfm+global"))
    pfm, mpfm, layered = runs["pfm"], runs["mpfm"], runs["mpfm+global"]
    return Section((name,), (
        Claim("fig7_pfm_fails", "with start, obstacle and goal collinear, PFM is trapped",
              name, f"PFM: {pfm.outcome}", pfm.outcome == "stall"),
        Claim("fig7_mpfm_alone", "MPFM alone reaches the goal in the collinear case", name,
              f"MPFM: {mpfm.outcome} (exact symmetry: nothing turns it aside)", mpfm.reached),
        Claim("fig7_global_reaches", "MPFM with the global layer reaches it", name,
              f"MPFM + global: {layered.outcome}, {layered.path_length_m:.2f} m",
              layered.reached),
    ))


def fig9(out: Path, rooms: Sequence[str]) -> Section:
    claims, names = [], []
    for room in rooms:
        name = f"{room}.png"
        run = _side_by_side(out, name, load_room(room), ("mpfm",))["mpfm"]
        names.append(name)
        claims.append(Claim(f"{room}_reaches", f"MPFM crosses the complex known room {room} "
                            "without touching an obstacle", name,
                            f"{run.outcome}, least clearance {run.min_clearance_m:.3f} m",
                            run.reached and run.min_clearance_m > 0))
    return Section(tuple(names), tuple(claims))


def fig10(out: Path) -> Section:
    name = "fig10_unknown_obstacle.png"
    scenario = load_room("fig10_partly_unknown")
    run = navigate_scenario(scenario, "mpfm")
    first = run.plans[0].waypoints
    margin = scenario.planner.safety_margin_m
    hit = [i for i in scenario.unknown_indices
           if path_blocked(first, scenario.obstacles[i], margin)]
    fig = new_figure(2 * PANEL_IN, PANEL_IN + 0.6)
    left, right = fig.subplots(1, 2)
    draw_room(left, scenario, paths=[PathLayer(first, "designed", "first plan")],
              title=f"first plan: hits {len(hit)} unknown obstacle(s)")
    for i in hit:  # the collision the first plan would cause
        o = scenario.obstacles[i]
        left.add_patch(Rectangle((o.x_m, o.y_m), o.width_m, o.depth_m, fill=False,
                                 edgecolor="#e00000", linewidth=2.5, hatch="xx", zorder=4.5))
    unknown = scenario.unknown_indices
    draw_room(right, scenario, sensed={unknown[i] for i in run.sensed},
              paths=[PathLayer(run.path, "designed", "flown plan")],
              replan_points=run.replan_points,
              title=f"re-planned: {run.outcome}, {run.replans} re-plan(s)")
    save_figure(fig, out / name, dpi=100, format="png")
    return Section((name,), (
        Claim("fig10_first_plan_collides", "the first plan, blind to the unknown obstacle, "
              "runs into it", name, f"{len(hit)} unknown obstacle(s) on the first plan",
              len(hit) > 0),
        Claim("fig10_replans", "sensing the new obstacle, the agent re-plans and reaches the "
              "goal", name, f"{run.replans} re-plan(s), {len(run.sensed)} sensed, "
              f"{run.outcome}", run.reached and run.replans >= len(hit)),
    ))

