"""The global layer: shortest route on a grid over the inflated map (Dijkstra), string-pulled.

MPFM alone cannot leave a U-shaped trap or the exactly collinear start-obstacle-goal case;
a complete planner supplies the intermediate goals it follows instead. The grid has a node
every `grid_resolution_m` whose Chebyshev clearance beyond the safety margin is at least
`route_clearance_m`, 8-connected; because that clearance is at least half a cell, the straight
edge between two free neighbours never enters a safety region. Start and goal join the grid by
straight, collision-free links to nearby free nodes. Shortest paths come from
`scipy.sparse.csgraph.dijkstra` (compiled, well tested; a few thousand nodes take about a
millisecond, so A*'s heuristic would not pay for its Python overhead). The node chain is then
string-pulled: from each kept vertex, jump to the farthest later node in straight sight.
In big rooms the fine search runs in the corridor of a coarser grid's path (see
`global_route`), so Dijkstra settles the corridor's nodes, not the whole room's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
import numpy.typing as npt
from scipy.ndimage import binary_dilation
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from groundstation.planning.geometry import Array
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import PlannerParams

Index = npt.NDArray[np.intp]

# Grid moves to the neighbours east, north, north-east and south-east; the others are the
# same edges seen from the far end (the graph is undirected).
_MOVES = ((1, 0), (0, 1), (1, 1), (1, -1))
# Big rooms: Dijkstra over every fine node grows with the area, so a grid above this many
# nodes (a 15 m room at 0.05 m) is searched in a corridor about a path found on a grid
# COARSE_FACTOR times coarser, CORRIDOR_CELLS coarse cells wide on either side.
WHOLE_GRID_NODES = 90_000
COARSE_FACTOR = 4
CORRIDOR_CELLS = 5


# The search's own node numbers: the start, the goal, then the grid nodes it covers.
START, GOAL = 0, 1


@dataclass(frozen=True, eq=False)
class GridSearch:
    """What a grid search leaves for the next re-plan to reuse (`route_repair`). Never
    written after it is made (its arrays are read-only), so a plan designed in a worker
    thread can hand it to the next one.

    The search numbers its own nodes: `START`, `GOAL`, then 2 + k for the grid node
    `grid_nodes[k]`, a flat index into `positions` (nx, ny, 2); `search_of` maps each flat
    grid index back (-1 outside the search). In a big room the search covers the corridor
    only, so its arrays, and a repair's copies of them, grow with the corridor, not with the
    room. `searched` is the grid mask of the nodes the search runs over (free, and within the
    corridor in a big room; a node a new box blocks keeps its number, unreachable);
    `distance` and `predecessor` are Dijkstra's from the goal, except at the `stale` nodes a
    repair left unsettled, whose distance is only a lower bound; `goal_links` the nodes
    linked to the goal; `chain` the path from `START` to `GOAL` and `kept` the indices into
    it of the string-pulled route's vertices; `guide` the coarse search behind the corridor,
    if any.
    """

    positions: Array
    searched: npt.NDArray[np.bool_]
    grid_nodes: Index
    search_of: Index
    distance: Array
    predecessor: Index
    stale: npt.NDArray[np.bool_]
    goal_links: Index
    goal_link_lengths: Array
    chain: Index
    kept: Index
    guide: Guide | None = None

    def __post_init__(self) -> None:
        for array in (self.positions, self.searched, self.grid_nodes, self.search_of,
                      self.distance, self.predecessor, self.stale, self.goal_links,
                      self.goal_link_lengths, self.chain, self.kept):
            array.flags.writeable = False

    def node_points(self, nodes: Index) -> Array:
        """(K, 2) the positions of grid nodes given by their search numbers."""
        points: Array = self.positions.reshape(-1, 2)[self.grid_nodes[nodes - 2]]
        return points


@dataclass(frozen=True, eq=False)
class Guide:
    """In a big room, the coarse search whose path's corridor the fine search ran in: the
    coarse nodes `cells` of the corridor, and the `corridor` itself, the fine nodes (of a
    grid of `fine_shape`) that take their marks."""

    coarse: GridSearch
    cells: npt.NDArray[np.bool_]
    fine_shape: tuple[int, int]

    def __post_init__(self) -> None:
        self.cells.flags.writeable = False

    @cached_property
    def corridor(self) -> npt.NDArray[np.bool_]:
        corridor = fine_nodes(self.cells, self.fine_shape)
        corridor.flags.writeable = False
        return corridor


@dataclass(frozen=True, eq=False)
class GlobalRoute:
    """A collision-free route: `vertices` (V, 2) from start to goal, `grid_length_m`, the
    length of the 8-connected grid path it was pulled from, and the `search` behind it
    (None for a straight route)."""

    vertices: Array
    grid_length_m: float
    search: GridSearch | None = None


@dataclass(frozen=True, eq=False)
class Grid:
    """Node positions (nx, ny, 2) and the mask of free nodes."""

    positions: Array
    free: npt.NDArray[np.bool_]

    @classmethod
    def over(cls, workspace: Workspace, params: PlannerParams) -> Grid:
        x_min, y_min, x_max, y_max = workspace.room
        res = params.grid_resolution_m
        xs = x_min + res * np.arange(int(np.floor((x_max - x_min) / res + 1e-9)) + 1)
        ys = y_min + res * np.arange(int(np.floor((y_max - y_min) / res + 1e-9)) + 1)
        positions = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)
        return cls(positions, workspace.free_on_grid(xs, ys, params.route_clearance_m))


def _grid_edges(free: npt.NDArray[np.bool_], res: float) -> tuple[Index, Index, Array]:
    """Both ends (flat node indices) and lengths of every edge between free neighbours."""
    nx, ny = free.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    heads: list[Index] = []
    tails: list[Index] = []
    lengths: list[Array] = []
    for dx, dy in _MOVES:
        ys_from = slice(max(0, -dy), ny - max(0, dy))
        ys_to = slice(max(0, dy), ny - max(0, -dy))
        both = free[: nx - dx, ys_from] & free[dx:, ys_to]
        heads.append(index[: nx - dx, ys_from][both])
        tails.append(index[dx:, ys_to][both])
        lengths.append(np.full(int(both.sum()), res * float(np.hypot(dx, dy))))
    return np.concatenate(heads), np.concatenate(tails), np.concatenate(lengths)


def links(workspace: Workspace, grid: Grid, point: Array, params: PlannerParams) -> tuple[
    Index, Array
]:
    """Free nodes near `point` reachable by a straight collision-free link, and the lengths."""
    reach_m = params.safety_margin_m + params.route_clearance_m + 3.0 * params.grid_resolution_m
    # Only the nodes of the square about `point` (one node of slack) can be within reach.
    low = np.searchsorted(grid.positions[:, 0, 0], point[0] - reach_m) - 1
    high = np.searchsorted(grid.positions[:, 0, 0], point[0] + reach_m, side="right") + 1
    low_y = np.searchsorted(grid.positions[0, :, 1], point[1] - reach_m) - 1
    high_y = np.searchsorted(grid.positions[0, :, 1], point[1] + reach_m, side="right") + 1
    ny = grid.free.shape[1]
    rows, cols = np.meshgrid(np.arange(max(low, 0), high), np.arange(max(low_y, 0), high_y),
                             indexing="ij")
    window = np.clip(rows, 0, grid.free.shape[0] - 1) * ny + np.clip(cols, 0, ny - 1)
    window = np.unique(window)  # flat indices in increasing order, as over the whole grid
    flat = grid.positions.reshape(-1, 2)
    offsets = flat[window] - point
    length = np.hypot(offsets[:, 0], offsets[:, 1])
    near = grid.free.ravel()[window] & (length <= reach_m)
    candidates: Index = window[near]
    sight = workspace.segments_clear(np.broadcast_to(point, (len(candidates), 2)),
                                     flat[candidates])
    linked: Index = candidates[sight]
    lengths: Array = length[near][sight]
    return linked, lengths


def string_pull(workspace: Workspace, chain: Array, see_extra_m: float) -> Index:
    """The indices into `chain` of the vertices a straight-sighted walker needs, from its
    first point to its last."""
    kept = [0]
    while kept[-1] < len(chain) - 1:
        i = kept[-1]
        later = chain[i + 1:]
        sight = workspace.segments_clear(np.broadcast_to(chain[i], later.shape), later,
                                         see_extra_m)
        visible = np.flatnonzero(sight)
        # The links to start and goal may be closer to obstacles than see_extra_m: then the
        # next node, an edge of the grid path and so collision-free, is taken as it is.
        kept.append(i + 1 + int(visible[-1]) if len(visible) else i + 1)
    return np.array(kept, dtype=np.intp)


def chain_points(search: GridSearch, chain: Index, start: Array, goal: Array) -> Array:
    """The points of a node `chain` of `search` from `START` to `GOAL`."""
    return np.concatenate([start[None, :], search.node_points(chain[1:-1]), goal[None, :]])


def _grid_path(
    workspace: Workspace, grid: Grid, start: Array, goal: Array, params: PlannerParams
) -> tuple[GridSearch, float] | None:
    """The shortest 8-connected path over the free nodes of `grid` and its length, as a
    `GridSearch` whose `kept` is still empty; None if there is none."""
    grid_nodes = np.flatnonzero(grid.free)
    search_of = np.full(grid.free.size, -1, dtype=np.intp)
    search_of[grid_nodes] = np.arange(2, len(grid_nodes) + 2)
    heads, tails, lengths = _grid_edges(grid.free, params.grid_resolution_m)
    start_links, start_lengths = links(workspace, grid, start, params)
    goal_links, goal_lengths = links(workspace, grid, goal, params)
    rows = np.concatenate([search_of[heads], np.full(len(start_links), START),
                           np.full(len(goal_links), GOAL)])
    cols = np.concatenate([search_of[tails], search_of[start_links], search_of[goal_links]])
    weights = np.concatenate([lengths, start_lengths, goal_lengths])
    size = len(grid_nodes) + 2
    graph = coo_matrix((weights, (rows, cols)), shape=(size, size)).tocsr()
    distance, predecessor = dijkstra(graph, directed=False, indices=GOAL,
                                     return_predecessors=True)
    if not np.isfinite(distance[START]):
        return None
    search = GridSearch(grid.positions, grid.free, grid_nodes, search_of, distance,
                        predecessor.astype(np.intp), np.zeros(size, dtype=bool),
                        search_of[goal_links], goal_lengths,
                        walk_chain(predecessor, START, GOAL), np.zeros(0, dtype=np.intp))
    return search, float(distance[START])


def walk_chain(predecessor: Index, start_node: int, goal_node: int) -> Index:
    """The node chain from `start_node` to `goal_node` along Dijkstra's predecessors."""
    chain = [start_node]
    while chain[-1] != goal_node:
        chain.append(int(predecessor[chain[-1]]))
    return np.array(chain, dtype=np.intp)


def coarse_params(params: PlannerParams) -> PlannerParams:
    """The parameters of the grid `COARSE_FACTOR` times coarser, with the clearance raised
    to half its cell."""
    res = COARSE_FACTOR * params.grid_resolution_m
    return replace(params, grid_resolution_m=res,
                   route_clearance_m=max(params.route_clearance_m, res / 2.0))


def corridor_cells(coarse: GridSearch, cells: int) -> npt.NDArray[np.bool_]:
    """The coarse nodes within `cells` coarse cells of the coarse search's path."""
    near = np.zeros(coarse.searched.size, dtype=bool)
    near[coarse.grid_nodes[coarse.chain[1:-1] - 2]] = True
    dilated: npt.NDArray[np.bool_] = binary_dilation(
        near.reshape(coarse.searched.shape), np.ones((3, 3), dtype=bool), iterations=cells)
    return dilated


def fine_nodes(cells: npt.NDArray[np.bool_], fine_shape: tuple[int, int]
               ) -> npt.NDArray[np.bool_]:
    """The nodes of a fine grid of `fine_shape` whose nearest coarse node is marked in
    `cells`. Every coarse node is the nearest of at least one fine node, so two masks of
    coarse nodes differ exactly where their fine masks do."""
    # As the nearest coarse index never falls along an axis, each coarse row (column) is
    # repeated over its run.
    runs = [np.bincount(np.minimum(np.rint(np.arange(n) / COARSE_FACTOR).astype(np.intp),
                                   m - 1), minlength=m)
            for n, m in zip(fine_shape, cells.shape, strict=True)]
    fine: npt.NDArray[np.bool_] = cells.repeat(runs[0], axis=0).repeat(runs[1], axis=1)
    return fine


def _corridor(
    workspace: Workspace, grid: Grid, start: Array, goal: Array, params: PlannerParams
) -> Guide | None:
    """The fine nodes within `CORRIDOR_CELLS` coarse cells of the shortest path on a grid
    `COARSE_FACTOR` times coarser, with that search (None if that grid has no path: its
    wider clearance can close a passage the fine grid has)."""
    coarse_at = coarse_params(params)
    found = _grid_path(workspace, Grid.over(workspace, coarse_at), start, goal, coarse_at)
    if found is None:
        return None
    return Guide(found[0], corridor_cells(found[0], CORRIDOR_CELLS), grid.free.shape)


def global_route(
    workspace: Workspace, start: Array, goal: Array, params: PlannerParams
) -> GlobalRoute | None:
    """The shortest collision-free route from `start` to `goal`, or None if there is none.

    Start and goal must be in free space. A straight route, when clear, is returned as it is.
    A grid of more than `WHOLE_GRID_NODES` nodes is searched first within the corridor of a
    coarser grid's path, and whole only when that corridor holds no path.
    """
    see_extra_m = params.route_clearance_m - params.grid_resolution_m / 2.0
    direct = np.hypot(*(goal - start))
    if workspace.segments_clear(start[None, :], goal[None, :], see_extra_m)[0]:
        return GlobalRoute(np.stack([start, goal]), float(direct))
    grid = Grid.over(workspace, params)
    found, guide = None, None
    if grid.free.size > WHOLE_GRID_NODES:
        guide = _corridor(workspace, grid, start, goal, params)
        if guide is not None:
            found = _grid_path(workspace, Grid(grid.positions, grid.free & guide.corridor),
                               start, goal, params)
    if found is None:
        guide = None
        found = _grid_path(workspace, grid, start, goal, params)
    if found is None:
        return None
    search, length_m = found
    chain = chain_points(search, search.chain, start, goal)
    kept = string_pull(workspace, chain, see_extra_m)
    return GlobalRoute(chain[kept], length_m, replace(search, kept=kept, guide=guide))
