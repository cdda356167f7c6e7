"""Medial-axis ("safe") planner: the paper's Nav2 plugin, on the skeleton of the free space.

Construction (per query):

1. traversable = every non-lethal cell (unknown too, at a high cost, unless ``allow_unknown=False``),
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

import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from skimage.morphology import skeletonize

from agent.planning.cache import VersionCache
from agent.planning.costmap import Costmap
from agent.planning.grid_ops import cell_penalty, line_of_sight, neighbour_offsets, string_pull
from agent.planning.query import MapData, build_map_data, elapsed_ms, prepare
from agent.planning.result import PlanResult, PlanStatus


@dataclass(frozen=True)
class MedialAxisConfig:
    allow_unknown: bool = True
    """Let the traversable set (and so the skeleton) include unknown (255) cells."""
    unknown_cost: int = 253
    """Cost an unknown cell counts as in the skeleton edge weights (Nav2 scale 0..253)."""
    cost_weight: float = 1.0
    """Edge weight = length * (1 + cost_weight * cost / 252), averaged over the edge's two cells."""
    straight_line_m: float = 2.0
    """Use the straight line when start and goal are closer than this and see each other."""
    smooth_window_cells: int = 6
    """Straighten the skeleton staircase with line-of-sight jumps of at most this many skeleton cells
    (0 = keep every skeleton cell). Small windows keep the path on the medial axis."""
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
    node_comp: np.ndarray
    """(n,) connected component of each node inside the skeleton graph."""
    skeleton_ms: float
    """Time spent in skeletonize alone, for the benchmark."""


def _pairs(shape: tuple[int, int], di: int, dj: int) -> tuple[tuple[slice, slice], tuple[slice, slice]]:
    """Slices selecting cells a and their neighbours b = a + (di, dj), both inside the crop."""
    h, w = shape
    ra = slice(0, h - di)
    rb = slice(di, h)
    if dj >= 0:
        ca, cb = slice(0, w - dj), slice(dj, w)
    else:
        ca, cb = slice(-dj, w), slice(0, w + dj)
    return (ra, ca), (rb, cb)


def build_skeleton_graph(
    costmap: Costmap, md: MapData, component: int, cfg: MedialAxisConfig
) -> SkeletonGraph:
    box = md.boxes[component - 1]
    assert box is not None
    comp = md.labels[box] == component
    t0 = time.perf_counter()
    skel = skeletonize(comp)
    skel_ms = elapsed_ms(t0)
    skel &= comp
    nodes = np.flatnonzero(skel)
    n = len(nodes)
    idx = np.full(skel.shape, -1, dtype=np.int64)
    idx.flat[nodes] = np.arange(n)
    pen = cell_penalty(costmap.cost[box], cfg.cost_weight, cfg.unknown_cost)
    rows, cols, wts = [], [], []
    for di, dj, step in neighbour_offsets():
        sa, sb = _pairs(skel.shape, di, dj)
        both = skel[sa] & skel[sb]
        if di and dj:  # no corner cutting: one of the two edge-adjacent cells must be traversable
            ca = (slice(sa[0].start + di, sa[0].stop + di), sa[1])
            cb = (sa[0], slice(sa[1].start + dj, sa[1].stop + dj))
            both &= comp[ca] | comp[cb]
        rows.append(idx[sa][both])
        cols.append(idx[sb][both])
        wts.append(step * costmap.res_m * 0.5 * (pen[sa][both] + pen[sb][both]))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    wv = np.concatenate(wts)
    graph = sparse.csr_matrix((wv, (r, c)), shape=(n, n))
    if n:
        _, node_comp = csgraph.connected_components(graph, directed=False)
    else:
        node_comp = np.zeros(0, dtype=np.int32)
    ii, jj = np.divmod(nodes, skel.shape[1])
    node_ij = np.column_stack([ii + box[0].start, jj + box[1].start]).astype(np.int64)
    return SkeletonGraph(box, skel, node_ij, graph, node_comp.astype(np.int32), skel_ms)


def _nearest_visible(
    trav: np.ndarray, node_ij: np.ndarray, allowed: np.ndarray | None, p_uv: np.ndarray, max_candidates: int
) -> int:
    """Index of the node nearest ``p_uv`` with a clear straight line to it, or -1."""
    cand = np.flatnonzero(allowed) if allowed is not None else np.arange(len(node_ij))
    if len(cand) == 0:
        return -1
    centres = node_ij[cand][:, ::-1] + 0.5  # (u, v)
    d2 = np.sum((centres - p_uv) ** 2, axis=1)
    limit = min(len(cand), max_candidates)
    # the nearest few usually see the point: partial sort first, full sort only when they all fail
    first = min(limit, 32)
    order = np.argpartition(d2, first - 1)[:first] if first < len(d2) else np.arange(len(d2))
    order = order[np.argsort(d2[order], kind="stable")]
    for m in order:
        if line_of_sight(trav, p_uv, centres[m]):
            return int(cand[m])
    if limit > first:
        for m in np.argsort(d2, kind="stable")[first:limit]:
            if line_of_sight(trav, p_uv, centres[m]):
                return int(cand[m])
    return -1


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
        self._maps: VersionCache[MapData] = VersionCache(2)
        self._skels: VersionCache[SkeletonGraph] = VersionCache(self.config.cache_size)
        self._trees: VersionCache[np.ndarray] = VersionCache(self.config.tree_cache_size)

    def _map_data(self, costmap: Costmap) -> tuple[MapData, bool]:
        return self._maps.get_or_build(
            costmap, self.config.allow_unknown, lambda: build_map_data(costmap, self.config.allow_unknown)
        )

    def skeleton(self, costmap: Costmap, component: int) -> tuple[SkeletonGraph, bool]:
        md, _ = self._map_data(costmap)
        key = (component, self.config.allow_unknown)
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
        entry = _nearest_visible(md.trav, sg.node_ij, None, q.start_uv, cfg.max_entry_candidates)
        if entry < 0:
            return PlanResult.failure(
                PlanStatus.UNREACHABLE,
                "no skeleton cell in line of sight of the start",
                elapsed_ms(t0),
                self.name,
            )
        same = sg.node_comp == sg.node_comp[entry]
        exit_ = _nearest_visible(md.trav, sg.node_ij, same, target_uv, cfg.max_entry_candidates)
        if exit_ < 0:
            return PlanResult.failure(
                PlanStatus.UNREACHABLE,
                "no skeleton cell connected to the start's entry point sees the goal",
                elapsed_ms(t0),
                self.name,
            )
        pred, cold_tree = self._trees.get_or_build(
            costmap, (q.component, cfg.allow_unknown, exit_), lambda: self._tree(sg, exit_)
        )
        chain = [entry]
        cur = entry
        while cur != exit_:
            cur = int(pred[cur])
            if cur < 0:  # cannot happen inside one graph component; kept as a guard against a bug
                return PlanResult.failure(
                    PlanStatus.UNREACHABLE, "skeleton graph walk broke", elapsed_ms(t0), self.name
                )
            chain.append(cur)
        skel_uv = sg.node_ij[np.asarray(chain)][:, ::-1] + 0.5
        if cfg.smooth_window_cells > 1:
            skel_uv = string_pull(md.trav, skel_uv, max_skip=cfg.smooth_window_cells)
        uv = np.concatenate([q.start_uv[None, :], skel_uv, target_uv[None, :]])
        path = uv * costmap.res_m + to_world
        return PlanResult.success(
            path,
            elapsed_ms(t0),
            self.name,
            cold=bool(cold),
            cold_tree=bool(cold_tree),
            straight=False,
            skeleton_ms=sg.skeleton_ms if cold else 0.0,
            skeleton_cells=n,
        )

    @staticmethod
    def _tree(sg: SkeletonGraph, exit_node: int) -> np.ndarray:
        _, pred = csgraph.dijkstra(sg.graph, directed=False, indices=exit_node, return_predecessors=True)
        return pred
