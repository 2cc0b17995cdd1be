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

The route is repaired the same way: beyond the point where the new grid path meets the old
one in the unaffected part, the old route's vertices are kept (their sight lines are checked
against the new obstacles), and only the part before is string-pulled again.

The search runs over the nodes the first search used: in a big room that is the corridor of
the first plan's coarse path. The coarse search is repaired too. When its new path leaves the
corridor (with room on either side), the corridor grows by the new path's own corridor, as a
plan from scratch would search it: the added free nodes join the shadow, searched afresh and
seeded through the same rim, so the route is never longer than the one from scratch. When the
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
    guide, added = search.guide, None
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
    found = repair_search(search, workspace, new_boxes, start, goal, params, added)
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
) -> tuple[GridSearch, npt.NDArray[np.bool_]] | None:
    """`search` repaired for `new_boxes` and the new `start` (its `kept` empty), and the
    mask of the nodes it had to search again; None when it does not apply. `added`, grid
    nodes outside the nodes searched so far, joins the search where free."""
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
    distance, predecessor = search.distance, search.predecessor
    redo = shadow[shadow >= 2]
    redo = redo[searched.ravel()[grid_nodes[redo - 2]]]
    fresh = np.zeros(0, dtype=np.intp)
    if added is not None:
        joining = _free_added(workspace, search.positions, added, params)
        offsets = search.positions[joining] - goal
        if np.any(np.hypot(offsets[:, 0], offsets[:, 1]) <= link_reach_m):
            return None  # the goal would have new links
        searched |= joining
        # The joining nodes are numbered after the others, which keep their numbers.
        joined = np.flatnonzero(joining)
        fresh = np.arange(len(distance), len(distance) + len(joined))
        grid_nodes = np.concatenate([grid_nodes, joined])
        search_of = search_of.copy()
        search_of[joined] = fresh
        distance = np.concatenate([distance, np.full(len(fresh), np.inf)])
        predecessor = np.concatenate([predecessor, np.full(len(fresh), _NO_NODE)])
        redo = np.concatenate([redo, fresh])
    affected = np.zeros(len(distance), dtype=bool)
    affected[shadow] = True
    affected[fresh] = True
    free = searched.ravel()
    # Edges of the shadow: to its own nodes once (forward moves), to its rim from any side.
    heads: list[Index] = []
    tails: list[Index] = []
    lengths: list[Array] = []
    cell = grid_nodes[redo - 2]
    i, j = np.divmod(cell, ny)
    for dx, dy in _ALL_MOVES:
        inside = (i + dx >= 0) & (i + dx < nx) & (j + dy >= 0) & (j + dy < ny)
        head = redo[inside]
        tail_cell = cell[inside] + dx * ny + dy
        on = free[tail_cell]
        head, tail = head[on], search_of[tail_cell[on]]
        keep = ~affected[tail] | ((dx, dy) in _FORWARD)
        heads.append(head[keep])
        tails.append(tail[keep])
        lengths.append(np.full(int(keep.sum()), res * float(np.hypot(dx, dy))))
    start_links, start_lengths = links(workspace, Grid(search.positions, searched), start, params)
    goal_links = search.goal_links
    shadow_goal = affected[goal_links] & free[grid_nodes[goal_links - 2]]  # goal links in redo
    heads += [np.full(len(start_links), START), goal_links[shadow_goal]]
    tails += [search_of[start_links], np.full(int(shadow_goal.sum()), GOAL)]
    lengths += [start_lengths, search.goal_link_lengths[shadow_goal]]
    head, tail, length = np.concatenate(heads), np.concatenate(tails), np.concatenate(lengths)
    # The rim: unaffected grid nodes next to the shadow, entering with their distance.
    tail_is_rim = (tail >= 2) & ~affected[tail]
    rim = np.unique(tail[tail_is_rim])
    rim = rim[np.isfinite(distance[rim])]
    keep = ~tail_is_rim | np.isfinite(distance[tail])  # a rim tail is one of `rim`
    head, tail, length = head[keep], tail[keep], length[keep]
    local_of = np.full(len(distance), -1, dtype=np.intp)
    global_of = np.concatenate([redo, rim, [START, GOAL]])
    local_of[global_of] = np.arange(len(global_of))
    top = len(global_of) - 1  # the goal node, as the super goal over the rim
    rows = np.concatenate([local_of[head], local_of[rim]])
    cols = np.concatenate([local_of[tail], np.full(len(rim), top)])
    weights = np.concatenate([length, distance[rim]])
    # The sparse graph drops explicit zeros: a zero-length link (a node on the goal) is kept.
    graph = coo_matrix((np.maximum(weights, 1e-12), (rows, cols)),
                       shape=(top + 1, top + 1)).tocsr()
    sub_distance, sub_predecessor = dijkstra(graph, directed=False, indices=top,
                                             return_predecessors=True)
    if not np.isfinite(sub_distance[top - 1]):
        return None
    new_distance = distance.copy()
    new_predecessor = predecessor.copy()
    new_distance[removed] = np.inf
    new_predecessor[removed] = _NO_NODE
    redone = np.concatenate([redo, [START]])
    local = np.concatenate([np.arange(len(redo)), [top - 1]])
    new_distance[redone] = sub_distance[local]
    new_predecessor[redone] = np.where(sub_predecessor[local] < 0, _NO_NODE,
                                       global_of[np.maximum(sub_predecessor[local], 0)])
    chain = walk_chain(new_predecessor, START, GOAL)
    return GridSearch(search.positions, searched, grid_nodes, search_of, new_distance,
                      new_predecessor, goal_links, search.goal_link_lengths, chain,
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
