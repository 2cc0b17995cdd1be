"""Path generation by following a force field (eqs. (4) and (6)), with honest outcomes.

Step rule. "The total force determines the subsequent direction and speed of the agent"
(sec. IV.A): the agent is a first-order point with unit mobility, q_dot = F(q, q_dot). For
MPFM the force holds the velocity term -2 rho_v q_dot of eq. (6), so the equation is implicit;
solving it gives

    q_dot = F_pos(q) / (1 + 2 rho_v) = -grad U(q) / (1 + 2 rho_v)

where F_pos is everything in F except that term (rho_v = 0 for PFM, eq. (4)). rho_v is thus
viscous drag: it does not turn the path, it slows the agent, most visibly as the attraction
fades near the goal, where the agent settles instead of overshooting.

This flow is stiff next to obstacles (the repulsion grows like 1/d^3), and an explicit step
there overshoots and chatters along every safety region. Each step is therefore linearly
implicit (Rosenbrock-Euler) in the directions where U curves upwards:

    (I + dt H+ / (1 + 2 rho_v)) delta = dt q_dot

with H+ the Hessian of U with its negative eigenvalues set to zero (a saddle's unstable
direction stays explicit, so the step never divides by zero). Along an obstacle the normal
part of the step shrinks to where the forces balance and the tangential part is untouched.
The step is then capped at `step_m` (speed `speed_mps` with dt = step_m / speed_mps) and
checked exactly against the safety regions.

The field is evaluated towards the intermediate goal of a `RouteTracker` (the goal itself
without the global layer). Progress is the fall of the remaining distance it reports.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from groundstation.planning.geometry import Array
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.outcome import Outcome
from groundstation.planning.params import PlannerParams
from groundstation.planning.route_tracker import RouteTracker

# (1, 2) position, (1, 2) goal, (N, 2) point obstacles -> (1, 2) position-dependent force
# and (1, 2, 2) Hessian of U
FieldAt = Callable[[Array, Array, Array], tuple[Array, Array]]
# (position, progress along the route) -> points that finish the path there (a previous
# path that reached the goal, `route_repair.rejoin_previous`), or None to go on
Rejoin = Callable[[Array, float], Array | None]


@dataclass(frozen=True, eq=False)
class FieldPath:
    """The points the agent passed through, from the start, and how the run ended."""

    outcome: Outcome
    points: Array
    reason: str


def stable_step(velocity: Array, hessian: Array, dt_s: float) -> Array:
    """Solve (I + dt H+) delta = dt velocity for a symmetric 2x2 H (see the module docstring;
    the drag is already divided into both)."""
    a, b, c = float(hessian[0, 0]), float(0.5 * (hessian[0, 1] + hessian[1, 0])), float(
        hessian[1, 1])
    mean, radius = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
    high, low = mean + radius, mean - radius
    vx, vy = float(velocity[0]) * dt_s, float(velocity[1]) * dt_s
    if high <= 0.0:
        return np.array([vx, vy])
    if low >= 0.0:  # H+ = H: solve the 2x2 system directly
        m00, m01, m11 = 1.0 + dt_s * a, dt_s * b, 1.0 + dt_s * c
        det = m00 * m11 - m01 * m01
        return np.array([(m11 * vx - m01 * vy) / det, (m00 * vy - m01 * vx) / det])
    # One positive eigenvalue: shrink only the component along its eigenvector e. Of the two
    # formulas for e take the larger; both vanish only for a multiple of I, handled above.
    ex, ey = (b, high - a) if abs(high - a) >= abs(high - c) else (high - c, b)
    norm = math.hypot(ex, ey)
    ex, ey = ex / norm, ey / norm
    along = (vx * ex + vy * ey) * (1.0 / (1.0 + dt_s * high) - 1.0)
    return np.array([vx + along * ex, vy + along * ey])


def follow_field(
    workspace: Workspace,
    field_at: FieldAt,
    drag: float,
    tracker: RouteTracker,
    params: PlannerParams,
    rejoin: Rejoin | None = None,
) -> FieldPath:
    """Follow the field from the start of the tracker's route to its goal, through the
    tracker's intermediate goals. `drag` is 2 rho_v (0 for PFM). `rejoin`, when given, may
    finish the path early with a previous path's remainder."""
    goal = tracker.route[-1]
    dt_s = params.dt_s
    q = tracker.route[0]
    points = [q]
    clearance = float(workspace.clearance(q[None, :])[0])
    if float(np.hypot(*(q - goal))) <= params.goal_tolerance_m:
        return FieldPath("reached", np.array(points), "already within the goal tolerance")
    target, best = tracker.update(q)
    # Only point obstacles within d0 act. Those within d0 + reach of `centre` include every
    # one that can act while the agent stays within `reach` of it: an exact, cheaper field.
    # Likewise the boxes within `box_radius_m`: a step from within `reach` of `centre` cannot
    # touch the safety region of another, and their clearance is at least d0 (so the
    # clearance of the near boxes, capped at d0, is exact below d0 and a lower bound above,
    # all that the step's collision test needs).
    reach_m = 5.0 * params.step_m
    box_radius_m = reach_m + params.step_m + workspace.margin_m + params.d0_m

    def look_around(at: Array) -> tuple[Array, Array, Workspace]:
        return (at, workspace.points_near(at, params.d0_m + reach_m),
                workspace.around(at, box_radius_m))

    centre, near, local = look_around(q)
    window = params.stall_window_steps
    best_history = deque([best], maxlen=window + 1)
    for _ in range(params.max_steps):
        if math.hypot(q[0] - centre[0], q[1] - centre[1]) > reach_m:
            centre, near, local = look_around(q)
        force, hessian = field_at(q[None, :], target[None, :], near)
        delta = stable_step(force[0] / (1.0 + drag), hessian[0] / (1.0 + drag), dt_s)
        length = float(np.hypot(*delta))
        if length > params.step_m:
            delta = delta * (params.step_m / length)
            length = params.step_m
        q_next = q + delta
        if clearance - length > params.step_m:
            # The clearance is 1-Lipschitz: the step stays clear, and clearance - length
            # bounds the next one from below by more than a step, as the next test needs.
            clearance_next = clearance - length
        else:
            clearance_next = min(float(local.clearance(q_next[None, :])[0]), params.d0_m)
            if local.step_collides(q, q_next, clearance, clearance_next):
                return FieldPath("collision", np.array(points),
                                 "the field leads into a safety region")
        q, clearance = q_next, clearance_next
        points.append(q)
        if float(np.hypot(*(q - goal))) <= params.goal_tolerance_m:
            return FieldPath("reached", np.array(points), "within the goal tolerance")
        target, remaining = tracker.update(q)
        if rejoin is not None and (tail := rejoin(q, tracker.progress_m)) is not None:
            return FieldPath("reached", np.concatenate([np.array(points), tail]),
                             "within the goal tolerance (the previous path from where the "
                             "repaired one met it)")
        best = min(best, remaining)
        best_history.append(best)
        if len(best_history) > window:
            progress = best_history[0] - best
            if progress < min(params.stall_progress_m, best / 2.0):
                return FieldPath(
                    "stall", np.array(points),
                    f"less than {params.stall_progress_m} m of progress in {window} steps "
                    "(local minimum or oscillation)",
                )
    return FieldPath("timeout", np.array(points), f"not there after {params.max_steps} steps")
