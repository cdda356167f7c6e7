"""Medial-axis ("safe") planner: the paper's Nav2 plugin, on the skeleton of the free space.

Construction (per query):

1. traversable = every non-lethal cell (unknown too, at a high cost, unless ``allow_unknown=False``;
   ``lethal_cost=253`` also blocks the inscribed zone, like the plugin's "free, costed and unknown"),
   restricted to the 4-connected component of the robot's cell;
2. that component is thinned to its skeleton (Zhang's method, ``skimage.morphology.skeletonize``, which measured
   fastest here; see docs/planners.md);
3. start and goal under ``straight_line_m`` apart with a clear line: the straight line, as the plugin does;
4. otherwise p_entry / p_exit are the skeleton cells closest to the robot / the goal that see it along a straight
   line inside the traversable set, and the path is robot -> p_entry (line), p_entry -> p_exit (Dijkstra on
   the 8-connected skeleton graph; an edge costs its length times the mean cell penalty of its two cells),
   p_exit -> goal (line).

Caches: the traversable set and components per map version; skeleton + CSR graph per (version, component);
the Dijkstra tree toward p_exit per (version, component, p_exit), so an agent replanning to the same goal from
a new pose pays only the entry search and a predecessor walk. No Python loop visits pixels: graph edges come
from shifted boolean arrays.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from skimage.graph import MCP_Geometric
from skimage.morphology import skeletonize

from agent.planning.cache import VersionCache
from agent.planning.costmap import Costmap
from agent.planning.grid_ops import (
    cell_penalty,
    line_of_sight,
    neighbour_offsets,
    segments_clear,
    smooth_chain,
    string_pull,
)
from agent.planning.query import MapData, build_map_data, elapsed_ms, prepare
from agent.planning.result import PlanResult, PlanStatus


@dataclass(frozen=True)
class MedialAxisConfig:
    allow_unknown: bool = True
    """Let the traversable set (and so the skeleton) include unknown (255) cells."""
    lethal_cost: int = 254
    """Known cells at or above this cost are blocked: 254 = only lethal (the default, every non-lethal cell is
    traversable), 253 = also the inscribed zone, where a circular robot's footprint touches an obstacle."""
    unknown_penalty: float = 4.0
    """Step-length multiplier inside unknown (255) cells: entering unexplored space costs this much more."""
    cost_weight: float = 1.0
    """Edge weight = length * (1 + cost_weight * cost / 252), averaged over the edge's two cells."""
    straight_line_m: float = 2.0
    """Use the straight line when start and goal are closer than this and see each other."""
    smooth_window_cells: int = 6
    """Straighten the skeleton staircase by keeping every n-th skeleton cell where the shortcut is clear
    (0 or 1 = keep every cell). Small strides keep the path on the medial axis."""
    trim_ends_m: float = 0.0
    """Deviation from the paper, off by default: drop skeleton cells at the start (goal) end of the chain, up to
    this far along it, when the start (goal) sees a later (earlier) chain cell directly, so the path does not
    walk back to the nearest skeleton cell before heading off. 1.0 m cuts the mean length ratio by 0.05-0.1
    for a few percent of clearance (docs/planners.md)."""
    max_entry_candidates: int = 4096
    """Nearest skeleton cells tried for p_entry / p_exit before giving up."""
    cache_size: int = 4
    """Skeleton graphs kept (one per map version and component)."""
    tree_cache_size: int = 8
    """Dijkstra trees kept (one per map version, component and p_exit)."""


@dataclass(frozen=True)
class SkeletonGraph:
    """The skeleton of one component (crop coordinates) and its 8-connected weighted graph."""

    box: tuple[slice, slice]
    mask: np.ndarray
    """bool crop: skeleton cells."""
    node_ij: np.ndarray
    """(n, 2) int64 full-map [i, j] of each node."""
    graph: sparse.csr_matrix
    """Symmetric (both directions stored), so csgraph runs with ``directed=True`` and skips a copy."""
    skeleton_ms: float
    """Time spent in skeletonize alone, for the benchmark."""

    @cached_property
    def node_comp(self) -> np.ndarray:
        """(n,) connected component of each node inside the skeleton graph (only needed when p_entry and the
        goal's nearest visible node turn out to be disconnected, so computed lazily)."""
        if len(self.node_ij) == 0:
            return np.zeros(0, dtype=np.int32)
        _, comp = csgraph.connected_components(self.graph, directed=True, connection="strong")
        return comp.astype(np.int32)

    @cached_property
    def node_uv(self) -> np.ndarray:
        """(n, 2) grid coordinates (u, v) of the node centres."""
        return np.column_stack([self.node_u, self.node_v])

    @cached_property
    def node_u(self) -> np.ndarray:
        return self.node_ij[:, 1] + 0.5

    @cached_property
    def node_v(self) -> np.ndarray:
        return self.node_ij[:, 0] + 0.5


def build_skeleton_graph(
    costmap: Costmap, md: MapData, component: int, cfg: MedialAxisConfig
) -> SkeletonGraph:
    box = md.box(component)
    comp = md.labels[box] == component
    t0 = time.perf_counter()
    skel = skeletonize(comp)
    skel_ms = elapsed_ms(t0)
    h, w = skel.shape
    nodes = np.flatnonzero(skel)
    n = len(nodes)
    ii, jj = np.divmod(nodes, w)
    pen = cell_penalty(costmap.cost[box][ii, jj], cfg.cost_weight, cfg.unknown_penalty)
    idx = np.full(h * w, -1, dtype=np.int32)
    idx[nodes] = np.arange(n, dtype=np.int32)
    # (n, 8) neighbour table, node-major, so flattening it gives CSR order directly (no COO sort)
    nbr = np.full((n, 8), -1, dtype=np.int64)
    wt = np.zeros((n, 8))
    for k, (di, dj, step) in enumerate(neighbour_offsets(both_ways=True)):
        ni, nj = ii + di, jj + dj
        inside = (ni >= 0) & (ni < h) & (nj >= 0) & (nj < w)
        b_ = np.where(inside, idx[np.where(inside, ni * w + nj, 0)], -1)
        if di and dj:  # no corner cutting: one of the two edge-adjacent cells must be traversable
            corner = comp[np.clip(ni, 0, h - 1), jj] | comp[ii, np.clip(nj, 0, w - 1)]
            b_ = np.where(corner, b_, -1)
        nbr[:, k] = b_
        wt[:, k] = step * costmap.res_m * 0.5 * (pen + pen[np.maximum(b_, 0)])
    has = nbr >= 0
    indptr = np.concatenate([[0], np.cumsum(has.sum(axis=1))])
    graph = sparse.csr_matrix((wt[has], nbr[has], indptr), shape=(n, n))
    node_ij = np.column_stack([ii + box[0].start, jj + box[1].start]).astype(np.int64)
    return SkeletonGraph(box, skel, node_ij, graph, skel_ms)


def _nearest_visible(
    trav: np.ndarray, sg: SkeletonGraph, allowed: np.ndarray | None, p_uv: np.ndarray, max_candidates: int
) -> int:
    """Index of the skeleton node nearest ``p_uv`` with a clear straight line to it, or -1."""
    d2 = (sg.node_u - p_uv[0]) ** 2 + (sg.node_v - p_uv[1]) ** 2
    n_ok = len(d2)
    if allowed is not None:
        d2 = np.where(allowed, d2, np.inf)
        n_ok = int(allowed.sum())
    if n_ok == 0:
        return -1
    centres = sg.node_uv
    cand = np.arange(len(d2))
    limit = min(n_ok, max_candidates)
    limit = min(len(cand), max_candidates)
    # widen a partial sort (32, 256, 2048, ...) instead of sorting every node: the nearest few usually see it
    done = 0
    k = min(limit, 32)
    while done < limit:
        part = np.argpartition(d2, k - 1)[:k] if k < len(d2) else np.arange(len(d2))
        part = part[np.argsort(d2[part], kind="stable")][done:k]
        vis = segments_clear(trav, np.repeat(p_uv[None, :], len(part), axis=0), centres[part])
        if vis.any():
            return int(cand[part[np.argmax(vis)]])
        done = k
        k = min(limit, k * 8)
    return -1


def _grid_link(
    md: MapData, sg: SkeletonGraph, component: int, p_uv: np.ndarray, allowed: np.ndarray | None
) -> tuple[int, np.ndarray]:
    """Fallback when no skeleton cell is in line of sight (a start tucked into a corner pocket): the
    shortest 4-connected path through the component to the nearest allowed skeleton cell, pulled straight.

    Returns ``(node, polyline)`` with the polyline (K, 2) in grid units from ``p_uv`` to the node's centre,
    or ``(-1, empty)``."""
    box = sg.box
    comp = md.labels[box] == component
    costs = np.where(comp, 1.0, np.inf)
    mcp = MCP_Geometric(costs, fully_connected=False)  # 4-connected: no corner cutting
    pi, pj = int(np.floor(p_uv[1])) - box[0].start, int(np.floor(p_uv[0])) - box[1].start
    nodes = np.arange(len(sg.node_ij)) if allowed is None else np.flatnonzero(allowed)
    if len(nodes) == 0:
        return -1, np.zeros((0, 2))
    local = sg.node_ij[nodes] - [box[0].start, box[1].start]
    cum, _ = mcp.find_costs([(pi, pj)], ends=[tuple(x) for x in local], find_all_ends=False)
    reach = cum[local[:, 0], local[:, 1]]
    if not np.isfinite(reach).any():
        return -1, np.zeros((0, 2))
    k = int(np.argmin(reach))
    cells = np.asarray(mcp.traceback(tuple(local[k])), dtype=np.float64)
    uv = np.column_stack([cells[:, 1] + box[1].start + 0.5, cells[:, 0] + box[0].start + 0.5])
    uv = np.concatenate([p_uv[None, :], uv])
    return int(nodes[k]), string_pull(md.trav, uv)


def _trim_ends(
    trav: np.ndarray, chain_uv: np.ndarray, start_uv: np.ndarray | None, goal_uv: np.ndarray | None, k: int
) -> np.ndarray:
    """Cut the chain's ends where the start (goal) sees a cell further along (earlier) within ``k`` cells."""
    lo, hi = 0, len(chain_uv) - 1
    if start_uv is not None:
        cand = np.arange(1, min(k, hi) + 1)
        vis = segments_clear(trav, np.repeat(start_uv[None, :], len(cand), axis=0), chain_uv[cand])
        if vis.any():
            lo = int(cand[np.flatnonzero(vis)[-1]])
    if goal_uv is not None:
        cand = np.arange(max(lo, hi - k), hi)
        if len(cand):
            vis = segments_clear(trav, chain_uv[cand], np.repeat(goal_uv[None, :], len(cand), axis=0))
            if vis.any():
                hi = int(cand[np.flatnonzero(vis)[0]])
    return chain_uv[lo : hi + 1]


class MedialAxisPlanner:
    """Paths along the skeleton of the free space: as far from obstacles as the map allows."""

    name = "medial-axis"

    def __init__(self, **config: object) -> None:
        self.config = MedialAxisConfig(**config)  # type: ignore[arg-type]
        if (
            self.config.straight_line_m < 0
            or self.config.cost_weight < 0
            or self.config.max_entry_candidates < 1
        ):
            raise ValueError("straight_line_m and cost_weight must be >= 0, max_entry_candidates >= 1")
        if self.config.trim_ends_m < 0:
            raise ValueError(f"trim_ends_m must be >= 0, got {self.config.trim_ends_m}")
        self._maps: VersionCache[MapData] = VersionCache(2)
        self._skels: VersionCache[SkeletonGraph] = VersionCache(self.config.cache_size)
        self._trees: VersionCache[_Tree] = VersionCache(self.config.tree_cache_size)

    def _map_data(self, costmap: Costmap) -> tuple[MapData, bool]:
        return self._maps.get_or_build(
            costmap,
            None,
            lambda: build_map_data(costmap, self.config.allow_unknown, self.config.lethal_cost),
        )

    def skeleton(self, costmap: Costmap, component: int) -> tuple[SkeletonGraph, bool]:
        md, _ = self._map_data(costmap)
        key = component
        return self._skels.get_or_build(
            costmap, key, lambda: build_skeleton_graph(costmap, md, component, self.config)
        )

    def skeleton_mask(self, costmap: Costmap, start_xy_m: tuple[float, float]) -> np.ndarray | None:
        """Full-map bool skeleton of the start's component (for drawing), or None off the traversable set."""
        md, _ = self._map_data(costmap)
        i, j = costmap.world_to_cell(*start_xy_m)
        if not costmap.in_bounds(i, j) or md.labels[i, j] == 0:
            return None
        sg, _ = self.skeleton(costmap, int(md.labels[i, j]))
        out = np.zeros(costmap.shape, dtype=bool)
        out[sg.box] = sg.mask
        return out

    def plan(
        self,
        costmap: Costmap,
        start_xy_m: tuple[float, float],
        goal_xy_m: tuple[float, float],
        goal_tolerance_m: float = 0.0,
    ) -> PlanResult:
        t0 = time.perf_counter()
        cfg = self.config
        md, cold_map = self._map_data(costmap)
        q = prepare(costmap, md, start_xy_m, goal_xy_m, goal_tolerance_m, self.name, t0)
        if isinstance(q, PlanResult):
            return q
        target_uv = q.goal_uv if q.exact_goal else q.goal_cells[0][::-1] + 0.5
        to_world = np.asarray(costmap.origin_xy_m)
        gap_m = float(np.hypot(*(target_uv - q.start_uv))) * costmap.res_m
        if gap_m < cfg.straight_line_m and line_of_sight(md.trav, q.start_uv, target_uv):
            path = np.stack([q.start_uv, target_uv]) * costmap.res_m + to_world
            return PlanResult.success(path, elapsed_ms(t0), self.name, cold=False, straight=True)
        sg, cold = self.skeleton(costmap, q.component)
        cold = cold or cold_map
        n = len(sg.node_ij)
        if n == 0:
            return PlanResult.failure(
                PlanStatus.NO_SKELETON, "the start's component has no skeleton", elapsed_ms(t0), self.name
            )
        head: np.ndarray | None = None  # grid links used when no skeleton cell is in line of sight
        tail: np.ndarray | None = None
        entry = _nearest_visible(md.trav, sg, None, q.start_uv, cfg.max_entry_candidates)
        if entry < 0:
            entry, head = _grid_link(md, sg, q.component, q.start_uv, None)
            if entry < 0:
                return PlanResult.failure(
                    PlanStatus.UNREACHABLE,
                    "no skeleton cell reachable from the start",
                    elapsed_ms(t0),
                    self.name,
                )
        exit_ = _nearest_visible(md.trav, sg, None, target_uv, cfg.max_entry_candidates)
        tree: _Tree | None = None
        cold_tree = False
        if exit_ >= 0:
            bound = 2.0 * float(np.hypot(*(sg.node_uv[entry] - sg.node_uv[exit_]))) * costmap.res_m + 1.0
            tree, cold_tree = self._tree_reaching(costmap, sg, q.component, exit_, entry, bound)
        if tree is None:  # the goal's nearest visible node is on a skeleton piece the entry cannot reach
            same = sg.node_comp == sg.node_comp[entry]
            exit_ = _nearest_visible(md.trav, sg, same, target_uv, cfg.max_entry_candidates)
            if exit_ < 0:
                exit_, tail = _grid_link(md, sg, q.component, target_uv, same)
                if exit_ < 0:
                    return PlanResult.failure(
                        PlanStatus.UNREACHABLE,
                        "no skeleton cell connected to the start's entry point reaches the goal",
                        elapsed_ms(t0),
                        self.name,
                    )
                tail = tail[::-1]
            tree, cold_tree = self._tree_reaching(costmap, sg, q.component, exit_, entry, math.inf)
            assert tree is not None  # same graph component: always reachable
        pred = tree.pred
        chain = [entry]
        cur = entry
        while cur != exit_:
            cur = int(pred[cur])
            if cur < 0:  # cannot happen once the entry is reached; kept as a guard against a bug
                return PlanResult.failure(
                    PlanStatus.UNREACHABLE, "skeleton graph walk broke", elapsed_ms(t0), self.name
                )
            chain.append(cur)
        skel_uv = sg.node_ij[np.asarray(chain)][:, ::-1] + 0.5
        trim_cells = int(round(cfg.trim_ends_m / costmap.res_m))
        if trim_cells > 0 and len(skel_uv) > 2:
            skel_uv = _trim_ends(
                md.known_trav,
                skel_uv,
                q.start_uv if head is None else None,
                target_uv if tail is None else None,
                trim_cells,
            )
        skel_uv = smooth_chain(md.known_trav, skel_uv, cfg.smooth_window_cells)
        uv = np.concatenate(
            [
                q.start_uv[None, :] if head is None else head[:-1],
                skel_uv,
                target_uv[None, :] if tail is None else tail[1:],
            ]
        )
        path = uv * costmap.res_m + to_world
        return PlanResult.success(
            path,
            elapsed_ms(t0),
            self.name,
            cold=bool(cold),
            cold_tree=bool(cold_tree),
            straight=False,
            grid_link=head is not None or tail is not None,
            skeleton_ms=sg.skeleton_ms if cold else 0.0,
            skeleton_cells=n,
        )

    def _tree_reaching(
        self, costmap: Costmap, sg: SkeletonGraph, component: int, exit_node: int, entry: int, bound: float
    ) -> tuple[_Tree | None, bool]:
        """A Dijkstra tree rooted at ``exit_node`` that reaches ``entry``, or None if nothing does.

        Dijkstra stops at a cost limit, doubled from ``bound`` until the entry is settled: a short query then
        settles only the nearby part of a large skeleton. Trees are cached with their limit and grown on reuse."""
        key = (component, exit_node)
        tree, built = self._trees.get_or_build(costmap, key, lambda: _dijkstra(sg, exit_node, bound))
        while not np.isfinite(tree.dist[entry]):
            if math.isinf(tree.limit):
                return None, built
            grown = max(bound, tree.limit * 4.0)
            tree = _dijkstra(sg, exit_node, grown if grown < tree.total_weight else math.inf)
            self._trees.put(costmap, key, tree)
            built = True
        return tree, built


@dataclass(frozen=True)
class _Tree:
    pred: np.ndarray
    dist: np.ndarray
    limit: float
    total_weight: float


def _dijkstra(sg: SkeletonGraph, root: int, limit: float) -> _Tree:
    total = float(sg.graph.data.sum())
    if limit >= total:
        limit = math.inf
    dist, pred = csgraph.dijkstra(
        sg.graph, directed=True, indices=root, return_predecessors=True, limit=limit
    )
    return _Tree(pred=pred, dist=dist, limit=limit, total_weight=total)
