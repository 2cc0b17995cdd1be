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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from groundstation.planning.geometry import Array
from groundstation.planning.obstacle_model import Workspace
from groundstation.planning.params import PlannerParams

Index = npt.NDArray[np.intp]

# Grid moves to the neighbours east, north, north-east and south-east; the others are the
# same edges seen from the far end (the graph is undirected).
_MOVES = ((1, 0), (0, 1), (1, 1), (1, -1))


@dataclass(frozen=True, eq=False)
class GlobalRoute:
    """A collision-free route: `vertices` (V, 2) from start to goal, and `grid_length_m`,
    the length of the 8-connected grid path it was pulled from."""

    vertices: Array
    grid_length_m: float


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
        clearance = workspace.clearance(positions.reshape(-1, 2), params.route_clearance_m)
        return cls(positions, (clearance >= 0.0).reshape(positions.shape[:2]))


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


def _links(workspace: Workspace, grid: Grid, point: Array, params: PlannerParams) -> tuple[
    Index, Array
]:
    """Free nodes near `point` reachable by a straight collision-free link, and the lengths."""
    reach_m = params.safety_margin_m + params.route_clearance_m + 3.0 * params.grid_resolution_m
    flat = grid.positions.reshape(-1, 2)
    offsets = flat - point
    length = np.hypot(offsets[:, 0], offsets[:, 1])
    candidates: Index = np.flatnonzero(grid.free.ravel() & (length <= reach_m))
    sight = workspace.segments_clear(np.broadcast_to(point, (len(candidates), 2)),
                                     flat[candidates])
    linked: Index = candidates[sight]
    lengths: Array = length[linked]
    return linked, lengths


def _string_pull(workspace: Workspace, chain: Array, see_extra_m: float) -> Array:
    """Keep the vertices of `chain` a straight-sighted walker needs, from start to goal."""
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
    vertices: Array = chain[kept]
    return vertices


def global_route(
    workspace: Workspace, start: Array, goal: Array, params: PlannerParams
) -> GlobalRoute | None:
    """The shortest collision-free route from `start` to `goal`, or None if there is none.

    Start and goal must be in free space. A straight route, when clear, is returned as it is.
    """
    see_extra_m = params.route_clearance_m - params.grid_resolution_m / 2.0
    direct = np.hypot(*(goal - start))
    if workspace.segments_clear(start[None, :], goal[None, :], see_extra_m)[0]:
        return GlobalRoute(np.stack([start, goal]), float(direct))
    grid = Grid.over(workspace, params)
    heads, tails, lengths = _grid_edges(grid.free, params.grid_resolution_m)
    nodes = grid.free.size
    start_node, goal_node = nodes, nodes + 1
    start_links, start_lengths = _links(workspace, grid, start, params)
    goal_links, goal_lengths = _links(workspace, grid, goal, params)
    rows = np.concatenate([heads, np.full(len(start_links), start_node),
                           np.full(len(goal_links), goal_node)])
    cols = np.concatenate([tails, start_links, goal_links])
    weights = np.concatenate([lengths, start_lengths, goal_lengths])
    graph = coo_matrix((weights, (rows, cols)), shape=(nodes + 2, nodes + 2)).tocsr()
    distance, predecessor = dijkstra(graph, directed=False, indices=goal_node,
                                     return_predecessors=True)
    if not np.isfinite(distance[start_node]):
        return None
    chain_nodes = [start_node]
    while chain_nodes[-1] != goal_node:
        chain_nodes.append(int(predecessor[chain_nodes[-1]]))
    flat = grid.positions.reshape(-1, 2)
    chain = np.array([start if n == start_node else goal if n == goal_node else flat[n]
                      for n in chain_nodes])
    return GlobalRoute(_string_pull(workspace, chain, see_extra_m), float(distance[start_node]))
