"""Re-planning after newly sensed obstacles by repairing the previous search (issue 18).

A new obstacle only removes grid nodes, so no distance to the goal can fall. Dijkstra's
distances from the goal (`GridSearch`) therefore stay exact at every node whose shortest-path
tree branch avoids the removed nodes; only the removed nodes' descendants in that tree (the
obstacle's "shadow", plus whatever hung on the previous start) need new distances. Those
are found by one `scipy.sparse.csgraph.dijkstra` over the shadow alone, seeded through its
rim: every unaffected neighbour enters with the distance it already had, through a
super-goal node (the multi-source trick LPA* and D* Lite implement by hand; here the
compiled search does it). The new start's distance is then exactly what a search over the
whole graph would give, and the new distances and predecessors are the next re-plan's
memory.

The repair is focused on the start, as LPA* is by its keys: as distances only grow, the
distance a node had bounds its new one from below, and a first pass settles only the nodes
of the shadow whose bound is within `DETOUR_M` of the start's (a limited `dijkstra`). The
nodes it leaves (mostly behind the drone) are kept `stale`, their distance a lower bound,
and join the next repair's shadow; when the first pass does not reach the start, a second
one settles them all.

The route is repaired the same way: beyond the point where the new grid path meets the old
one in the unaffected part, the old route's vertices are kept (their sight lines are checked
against the new obstacles), and only the part before is string-pulled again.

The search runs over the nodes the first search used: in a big room that is the corridor of
the first plan's coarse path. The coarse search is repaired too. When its new path leaves the
corridor (with room on either side), the corridor grows by the new path's own corridor, as a
plan from scratch would search it: the added free nodes join the shadow, searched afresh and
seeded through the same rim, so the route is never longer than the one from scratch (as
they may shorten the distances of the others, the bounds of the first pass then come from
the straight way through their bounding box). When the
repair does not apply or finds nothing (no path in the corridor, an obstacle removed or
changed, one near the goal's links, the corridor growing there), the caller plans from
scratch instead, so `no_path` keeps its meaning.

The field path is repaired last (`rejoin_previous`): MPFM follows the repaired route until it
runs into the previous path where that is out of the new obstacles' reach and the route is
the shared one, and the previous path's remainder finishes it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, dijkstra

from groundstation.planning.field_follower import Rejoin
from groundstation.planning.geometry import Array, box_distance, point_to_segment
from groundstation.planning.global_route import (
    CORRIDOR_CELLS,
    GOAL,
    START,
    GlobalRoute,
    Grid,
    GridSearch,
    Guide,
    Index,
    chain_points,
    coarse_params,
    corridor_cells,
    fine_nodes,
    links,
    string_pull,
    walk_chain,
)
from groundstation.planning.obstacle_model import Workspace, block_on_grid
from groundstation.planning.params import PlannerParams

# Every grid move, as (dx, dy); the first four are `global_route`'s (each undirected edge
# once), the other four the same edges seen from the far end.
_FORWARD = ((1, 0), (0, 1), (1, 1), (1, -1))
_ALL_MOVES = _FORWARD + tuple((-dx, -dy) for dx, dy in _FORWARD)
_NO_NODE = -9999  # scipy's predecessor for "none"
# A repaired plan's field path takes the previous path over once it runs within this of it
# on the shared part of the route, out of the new obstacles' reach: from there the field
# (the same point obstacles, the same carrot) would retrace it to within about this much.
REJOIN_M = 0.01
# A repair first settles only the nodes whose distance can be within this much of the
# start's lower bound (every distance only grows, so the old one bounds the new from
# below) or of its distance on the coarse grid: a detour around a sensed box adds well
# under that. When the start is farther, the repair widens to every node that lost its
# distance.
DETOUR_M = 3.0
# In a big room the repaired coarse path, grown by this many coarse cells, must lie in the
# fine search's corridor (`global_route.CORRIDOR_CELLS` on either side of the first coarse
# path), or the corridor grows.
GUIDE_CELLS = 2


@dataclass(frozen=True, eq=False)
class RepairedRoute:
    """A repaired route, and the arc length along it after which it is the previous route's
    (`shared_from_m`; the route's length when nothing is shared)."""

    route: GlobalRoute
    shared_from_m: float


def _shadow(search: GridSearch, removed: Index) -> Index:
    """Every node whose predecessor chain to the goal passes through `removed` (included)."""
    n = len(search.distance)
    child = np.flatnonzero(search.predecessor >= 0)
    source = n  # a super source above every removed node
    rows = np.concatenate([search.predecessor[child], np.full(len(removed), source)])
    cols = np.concatenate([child, removed])
    tree = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    order: Index = breadth_first_order(tree, source, directed=True, return_predecessors=False)
    return order[1:]


def repair_route(
    search: GridSearch, workspace: Workspace, new_boxes: Array, start: Array, goal: Array,
    params: PlannerParams,
) -> RepairedRoute | None:
    """The route from `start` to the goal of `search` in `workspace`, which is the searched
    workspace with `new_boxes` added; None when the repair does not apply (see the module
    docstring): plan from scratch then."""
    guide, added, estimate_m = search.guide, None, 0.0
    if guide is not None:
        coarse = repair_search(guide.coarse, workspace, new_boxes, start, goal,
                               coarse_params(params))
        if coarse is None:
            return None
        cells = guide.cells
        # Where the new coarse path leaves the corridor (with room on either side), a plan
        # from scratch may go another way: search its corridor too. (Compared on the coarse
        # grid: the fine masks differ exactly where the coarse ones do.)
        if np.any(corridor_cells(coarse[0], GUIDE_CELLS) & ~cells):
            grown = cells | corridor_cells(coarse[0], CORRIDOR_CELLS)
            added = fine_nodes(grown & ~cells, guide.fine_shape)
            cells = grown
        guide = Guide(coarse[0], cells, guide.fine_shape)
        estimate_m = float(coarse[0].distance[START])
    found = repair_search(search, workspace, new_boxes, start, goal, params, added, estimate_m)
    if found is None:
        return None
    repaired, affected = found
    vertices, kept, shared_from_m = _repaired_vertices(search, repaired, workspace, new_boxes,
                                                       affected, start, goal, params)
    return RepairedRoute(GlobalRoute(vertices, float(repaired.distance[START]),
                                     replace(repaired, kept=kept, guide=guide)),
                         shared_from_m)


def _free_added(workspace: Workspace, positions: Array, added: npt.NDArray[np.bool_],
                params: PlannerParams) -> npt.NDArray[np.bool_]:
    """The nodes of `added` that are free in `workspace`, worked out over their bounding
    window only."""
    rows, cols = np.nonzero(added)
    free = np.zeros_like(added)
    if len(rows) == 0:
        return free
    i0, i1, j0, j1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    free[i0:i1, j0:j1] = added[i0:i1, j0:j1] & workspace.free_on_grid(
        positions[i0:i1, 0, 0], positions[0, j0:j1, 1], params.route_clearance_m)
    return free


def repair_search(
    search: GridSearch, workspace: Workspace, new_boxes: Array, start: Array, goal: Array,
    params: PlannerParams, added: npt.NDArray[np.bool_] | None = None,
    estimate_m: float = 0.0,
) -> tuple[GridSearch, npt.NDArray[np.bool_]] | None:
    """`search` repaired for `new_boxes` and the new `start` (its `kept` empty), and the
    mask of the nodes whose distance it could not keep; None when it does not apply.
    `added`, grid nodes outside the nodes searched so far, joins the search where free.
    `estimate_m`, the start's new distance on a coarser grid, if known, widens the first
    pass (see `DETOUR_M`)."""
    res = params.grid_resolution_m
    link_reach_m = params.safety_margin_m + params.route_clearance_m + 3.0 * res
    if np.any(box_distance(goal[None, :], new_boxes) <= link_reach_m + params.safety_margin_m):
        return None  # the goal's links may have changed
    nx, ny = search.searched.shape
    searched = search.searched.copy()
    block_on_grid(searched, search.positions[:, 0, 0], search.positions[0, :, 1], new_boxes,
                  params.safety_margin_m, params.route_clearance_m)
    blocked = np.flatnonzero(search.searched & ~searched)
    removed = np.concatenate([search.search_of[blocked], [START]])
    shadow = _shadow(search, removed)
    grid_nodes, search_of = search.grid_nodes, search.search_of
    lower, predecessor, stale = search.distance, search.predecessor, search.stale
    fresh = np.zeros(0, dtype=np.intp)
    if added is not None:
        joining = _free_added(workspace, search.positions, added, params)
        offsets = search.positions[joining] - goal
        if np.any(np.hypot(offsets[:, 0], offsets[:, 1]) <= link_reach_m):
            return None  # the goal would have new links
        searched |= joining
        # The joining nodes are numbered after the others, which keep their numbers.
        joined = np.flatnonzero(joining)
        fresh = np.arange(len(lower), len(lower) + len(joined))
        grid_nodes = np.concatenate([grid_nodes, joined])
        search_of = search_of.copy()
        search_of[joined] = fresh
        lower = np.concatenate([lower, np.full(len(fresh), np.inf)])
        predecessor = np.concatenate([predecessor, np.full(len(fresh), _NO_NODE)])
        stale = np.concatenate([stale, np.zeros(len(fresh), dtype=bool)])
    free = searched.ravel()
    # The nodes without an exact distance: the shadow, the stale, the joining ones. When
    # nodes are only removed, distances only grow, so the distance each had bounds its new
    # one from below. Nodes joining can shorten them: a way through those is at least the
    # way to their bounding box and on from the one nearest to the goal, straight.
    unsettled = stale.copy()
    unsettled[shadow] = True
    unsettled[fresh] = True
    unsettled[removed] = False
    affected = unsettled.copy()
    affected[removed] = True
    region = np.flatnonzero(unsettled)
    if len(fresh):
        points = search.positions.reshape(-1, 2)
        joined_points = points[grid_nodes[fresh - 2]]
        around = np.concatenate([joined_points.min(axis=0), joined_points.max(axis=0)])
        on_from = np.hypot(*(joined_points - goal).T).min()
        lower = lower.copy()
        lower[region] = np.minimum(lower[region], on_from + box_distance(
            points[grid_nodes[region - 2]], around[None, :])[:, 0])
    start_links, start_lengths = links(workspace, Grid(search.positions, searched), start, params)
    start_links = search_of[start_links]
    if len(start_links) == 0:
        return None
    cell_of_region = grid_nodes[region - 2]
    goal_links = search.goal_links

    def settle(limit_m: float) -> tuple[Array, Index, npt.NDArray[np.bool_]] | None:
        """Distances, predecessors and stale mask with every node of the region within
        `limit_m` of the goal settled, or None when the start is not."""
        within = lower[region] <= limit_m
        redo = region[within]
        in_redo = np.zeros(len(lower), dtype=bool)
        in_redo[redo] = True
        # Edges of the nodes to settle: to each other once (forward moves), to the settled
        # rim from any side, none to the region's nodes beyond the limit.
        heads: list[Index] = []
        tails: list[Index] = []
        lengths: list[Array] = []
        cell = cell_of_region[within]
        i, j = np.divmod(cell, ny)
        for dx, dy in _ALL_MOVES:
            inside = (i + dx >= 0) & (i + dx < nx) & (j + dy >= 0) & (j + dy < ny)
            head = redo[inside]
            tail_cell = cell[inside] + dx * ny + dy
            on = free[tail_cell]
            head, tail = head[on], search_of[tail_cell[on]]
            keep = np.where(in_redo[tail], (dx, dy) in _FORWARD, ~unsettled[tail])
            heads.append(head[keep])
            tails.append(tail[keep])
            lengths.append(np.full(int(keep.sum()), res * float(np.hypot(dx, dy))))
        linked = in_redo[start_links] | ~unsettled[start_links]
        to_goal = in_redo[goal_links]
        heads += [np.full(int(linked.sum()), START), goal_links[to_goal]]
        tails += [start_links[linked], np.full(int(to_goal.sum()), GOAL)]
        lengths += [start_lengths[linked], search.goal_link_lengths[to_goal]]
        head, tail, length = np.concatenate(heads), np.concatenate(tails), np.concatenate(lengths)
        # The rim: settled grid nodes next to those, entering with their distance.
        tail_is_rim = (tail >= 2) & ~unsettled[tail]
        keep = ~tail_is_rim | (np.isfinite(lower[tail]) & (lower[tail] <= limit_m))
        head, tail, length = head[keep], tail[keep], length[keep]
        rim = np.unique(tail[tail_is_rim[keep]])
        local_of = np.full(len(lower), -1, dtype=np.intp)
        global_of = np.concatenate([redo, rim, [START, GOAL]])
        local_of[global_of] = np.arange(len(global_of))
        top = len(global_of) - 1  # the goal node, as the super goal over the rim
        rows = np.concatenate([local_of[head], local_of[rim]])
        cols = np.concatenate([local_of[tail], np.full(len(rim), top)])
        weights = np.concatenate([length, lower[rim]])
        # The sparse graph drops explicit zeros: a zero-length link (a node on the goal) is
        # kept.
        graph = coo_matrix((np.maximum(weights, 1e-12), (rows, cols)),
                           shape=(top + 1, top + 1)).tocsr()
        sub_distance, sub_predecessor = dijkstra(graph, directed=False, indices=top,
                                                 return_predecessors=True, limit=limit_m)
        if not np.isfinite(sub_distance[top - 1]):
            return None
        new_distance = lower.copy()
        new_predecessor = predecessor.copy()
        new_distance[removed] = np.inf
        new_predecessor[removed] = _NO_NODE
        new_predecessor[region] = _NO_NODE
        # A node left beyond the limit keeps a lower bound: the limit, or what it had.
        local = np.concatenate([np.arange(len(redo)), [top - 1]])
        done = np.isfinite(sub_distance[local])
        redone = np.concatenate([redo, [START]])[done]
        new_distance[redo] = limit_m
        new_distance[redone] = sub_distance[local[done]]
        new_predecessor[redone] = np.where(sub_predecessor[local[done]] < 0, _NO_NODE,
                                           global_of[np.maximum(sub_predecessor[local[done]], 0)])
        new_stale = unsettled.copy()
        new_stale[redone[redone >= 2]] = False
        return new_distance, new_predecessor, new_stale

    # First only the nodes within a detour of the start's lower bound (or of the estimate);
    # all when that does not reach the start (a box that closed a passage).
    bound_m = max(float(np.min(start_lengths + lower[start_links])), estimate_m)
    settled = settle(bound_m + DETOUR_M) or settle(np.inf)
    if settled is None:
        return None
    new_distance, new_predecessor, new_stale = settled
    chain = walk_chain(new_predecessor, START, GOAL)
    return GridSearch(search.positions, searched, grid_nodes, search_of, new_distance,
                      new_predecessor, new_stale, goal_links, search.goal_link_lengths, chain,
                      np.zeros(0, dtype=np.intp)), affected


def _repaired_vertices(
    search: GridSearch, repaired: GridSearch, workspace: Workspace, new_boxes: Array,
    affected: npt.NDArray[np.bool_], start: Array, goal: Array, params: PlannerParams,
) -> tuple[Array, Index, float]:
    """The vertices of the route of `repaired` (which repairs `search`), their indices into
    its chain, and the arc length along it from which on it runs along the previous route."""
    see_extra_m = params.route_clearance_m - params.grid_resolution_m / 2.0
    chain = repaired.chain
    points = chain_points(repaired, chain, start, goal)
    old_chain, old_kept = search.chain, search.kept
    # Where the new chain meets the old one in the unaffected part, it is the old one on.
    position_in_old = np.full(len(affected), -1, dtype=np.intp)
    unaffected = ~affected[old_chain[1:]]
    position_in_old[old_chain[1:][unaffected]] = np.flatnonzero(unaffected) + 1
    met = np.flatnonzero(position_in_old[chain[1:]] >= 0)
    if len(met) == 0:
        kept = string_pull(workspace, points, see_extra_m)
        return points[kept], kept, _length_m(points[kept])
    t = int(met[0]) + 1
    offset = t - int(position_in_old[chain[t]])  # new index = old index + offset
    later = old_kept[old_kept >= t - offset]
    # The old route's sight lines beyond the join must keep the sight clearance from the new
    # obstacles (they had it, or were a grid edge, from the others).
    old_vertices = points[later + offset]
    only_new = Workspace(workspace.room, new_boxes, workspace.margin_m, workspace.spacing_m)
    clear = (only_new.segments_clear(old_vertices[:-1], old_vertices[1:], see_extra_m)
             if len(later) > 1 else np.ones(0, dtype=bool))
    blocked = np.flatnonzero(~clear)
    first = int(blocked[-1]) + 1 if len(blocked) else 0
    join = int(later[first]) + offset
    head = string_pull(workspace, points[: join + 1], see_extra_m)
    kept = np.concatenate([head, later[first + 1:] + offset])
    shared_from_m = _length_m(points[head])
    # When the leg into the join vertex lies along the previous route's leg into it, the
    # shared part begins where both legs do (the carrot is the same point there too).
    before = np.flatnonzero(old_kept == later[first])[0] - 1
    if before >= 1 and len(head) >= 2:
        old_leg = points[join] - search.node_points(old_chain[old_kept[before:before + 1]])[0]
        new_leg = points[join] - points[head[-2]]
        cross = old_leg[0] * new_leg[1] - old_leg[1] * new_leg[0]
        if abs(cross) <= 1e-9 * float(np.hypot(*old_leg) * np.hypot(*new_leg)) \
                and float(old_leg @ new_leg) > 0.0:
            shared_from_m -= min(float(np.hypot(*old_leg)), float(np.hypot(*new_leg)))
    return points[kept], kept, shared_from_m


def rejoin_previous(workspace: Workspace, waypoints: Array, new_boxes: Array,
                    shared_from_m: float, params: PlannerParams) -> Rejoin:
    """When the field path of a repaired route may finish along the previous path
    `waypoints` (which reached the goal): past `shared_from_m` along the route, within
    `REJOIN_M` of a part of it no new point obstacle acts on, one clear step from its next
    waypoint."""
    near = np.flatnonzero(box_distance(waypoints, new_boxes).min(axis=1)
                          <= params.d0_m + params.step_m)
    first = int(near[-1]) + 1 if len(near) else 0
    a, b = waypoints[first:-1], waypoints[first + 1:]

    def rejoin(q: Array, progress_m: float) -> Array | None:
        if progress_m < shared_from_m or len(a) == 0:
            return None
        gap = point_to_segment(q[None, :], a, b)
        leg = int(np.argmin(gap))
        ahead = b[leg]
        if gap[leg] >= REJOIN_M or float(np.hypot(*(ahead - q))) > params.step_m:
            return None
        if not workspace.segments_clear(q[None, :], ahead[None, :])[0]:
            return None
        tail: Array = waypoints[first + leg + 1:]
        return tail

    return rejoin


def _length_m(vertices: Array) -> float:
    return float(np.hypot(*np.diff(vertices, axis=0).T).sum())
