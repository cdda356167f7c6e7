"""The skeleton of one traversable component as a weighted graph, and Dijkstra trees over it.

The skeleton is Zhang's thinning (``skimage.morphology.skeletonize``) of the component's bounding-box crop.
Its cells are the graph's nodes; 8-connected neighbours (no corner cutting) are joined by an edge costing its
length (metres) times the mean of its two cells' penalties. A cell's penalty is ``1 + cost_weight * cost / 252``
(``unknown_penalty`` in unknown cells), optionally times ``1 + clearance_weight * max(0, 1 - c / c_ref)`` with
``c`` the cell's clearance (metres to the nearest lethal cell), which makes narrow stretches of
the skeleton dearer than wide corridors where the Nav2 cost (zero beyond the inflation radius) cannot tell
them apart.

Trees are rooted at a virtual node (index ``n``) joined to the chosen exit candidates by their straight-line
costs, so one Dijkstra gives, for every skeleton node, the cheapest "skeleton path + exit line" to the goal.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph
from skimage.morphology import skeletonize

from agent.planning.costmap import LETHAL, Costmap
from agent.planning.grid_ops import neighbour_offsets, penalty_table
from agent.planning.query import MapData, elapsed_ms

CLEARANCE_CAP_M = 2.0
"""Without a clearance field on the cost map, clearance is computed exactly up to this (or clearance_ref_m)."""


@dataclass(frozen=True)
class SkeletonGraph:
    """The skeleton of one component (crop coordinates) and its 8-connected weighted graph."""

    box: tuple[slice, slice]
    mask: np.ndarray
    """bool crop: skeleton cells."""
    node_ij: np.ndarray
    """(n, 2) int64 full-map [i, j] of each node."""
    graph: sparse.csr_matrix
    """(n, n), symmetric (both directions stored), so csgraph runs with ``directed=True`` and skips a copy."""
    skeleton_ms: float
    """Time spent in skeletonize alone, for the benchmark."""
    clearance_m: np.ndarray | None
    """float32 crop: metres from each cell centre to the nearest lethal cell (None unless a clearance-aware
    option asked for it; see :func:`crop_clearance_m`)."""
    mean_penalty: float = 1.0
    """Mean cell penalty over the nodes: converts metres into edge-cost units for Dijkstra's first limit."""
    _reps: dict[int, tuple[np.ndarray, int, int]] = field(default_factory=dict, repr=False, compare=False)

    @cached_property
    def node_comp(self) -> np.ndarray:
        """(n,) connected component of each node inside the skeleton graph (only needed when the start's and
        the goal's visible nodes turn out to be disconnected, so computed lazily)."""
        if len(self.node_ij) == 0:
            return np.zeros(0, dtype=np.int32)
        _, comp = csgraph.connected_components(self.graph, directed=True, connection="strong")
        return comp.astype(np.int32)

    @cached_property
    def node_uv(self) -> np.ndarray:
        """(n, 2) grid coordinates (u, v) of the node centres."""
        return np.column_stack([self.node_ij[:, 1] + 0.5, self.node_ij[:, 0] + 0.5])

    @cached_property
    def total_weight(self) -> float:
        return float(self.graph.data.sum())

    def block_representatives(self, stride: int) -> tuple[np.ndarray, int, int]:
        """One node per ``stride`` x ``stride`` block of map cells (blocks aligned to multiples of ``stride``):
        the block's first node in raster order, so a candidate search sees a skeleton chain every ``stride``
        cells instead of at every cell (neighbouring cells offer almost the same path).

        Returns ``(table, bi0, bj0)``: ``table[bi - bi0, bj - bj0]`` is the representative's id in block
        (bi, bj), -1 for an empty block. Nodes are in raster order, so a block's first node is its smallest id:
        a scatter-min into the block table (np.unique's sort took 6x longer on willow-full's 39,000 nodes, and
        the table is 64x smaller than a per-cell one)."""
        got = self._reps.get(stride)
        if got is None:
            s = max(stride, 1)
            n = len(self.node_ij)
            bi, bj = self.node_ij[:, 0] // s, self.node_ij[:, 1] // s
            bi0, bj0 = (int(bi[0]), int(bj.min())) if n else (0, 0)
            nbi, nbj = (int(bi[-1]) - bi0 + 1, int(bj.max()) - bj0 + 1) if n else (0, 0)
            first = np.full(nbi * nbj, n, dtype=np.int32)
            np.minimum.at(first, (bi - bi0) * nbj + (bj - bj0), np.arange(n, dtype=np.int32))
            first[first == n] = -1
            got = self._reps[stride] = (first.reshape(nbi, nbj), bi0, bj0)
        return got

    def nodes_near(self, p_uv: np.ndarray, radius_cells: float, stride: int) -> np.ndarray:
        """Ids (ascending, i.e. in raster order) of the block representatives (:meth:`block_representatives`)
        whose cell lies in the crop window of half-width ``ceil(radius_cells)`` around ``p_uv`` and within
        ``radius_cells`` of it, read from the blocks the window overlaps instead of a distance over every
        node."""
        table, bi0, bj0 = self.block_representatives(stride)
        s = max(stride, 1)
        r = int(math.ceil(radius_cells))
        pi, pj = int(math.floor(p_uv[1])), int(math.floor(p_uv[0]))
        rows, cols = self.box
        i_lo, i_hi = max(rows.start, pi - r), min(rows.stop, pi + r + 1)
        j_lo, j_hi = max(cols.start, pj - r), min(cols.stop, pj + r + 1)
        if i_lo >= i_hi or j_lo >= j_hi:
            return np.zeros(0, dtype=np.int64)
        sub = table[
            max(0, i_lo // s - bi0) : max(0, (i_hi - 1) // s - bi0 + 1),
            max(0, j_lo // s - bj0) : max(0, (j_hi - 1) // s - bj0 + 1),
        ]
        ids = sub[sub >= 0]
        ij = self.node_ij[ids]
        ids = np.sort(ids[(ij[:, 0] >= i_lo) & (ij[:, 0] < i_hi) & (ij[:, 1] >= j_lo) & (ij[:, 1] < j_hi)])
        d2 = ((self.node_uv[ids] - p_uv) ** 2).sum(axis=1)
        return ids[d2 <= radius_cells**2].astype(np.int64)


def crop_clearance_m(costmap: Costmap, box: tuple[slice, slice], cap_m: float) -> np.ndarray:
    """float32 crop: metres from each cell centre to the nearest lethal cell centre.

    Sliced from ``costmap.clearance_m`` when the cost map carries it (``Costmap.from_occupancy`` keeps its
    inflation's distance transform). Otherwise only the crop grown by ``cap_m`` is transformed, which is exact
    up to ``cap_m`` (a lethal cell further out cannot be nearer than that); values are then capped at it."""
    if costmap.clearance_m is not None:
        return costmap.clearance_m[box]
    pad = int(math.ceil(cap_m / costmap.res_m))
    h, w = costmap.shape
    i0, i1 = max(0, box[0].start - pad), min(h, box[0].stop + pad)
    j0, j1 = max(0, box[1].start - pad), min(w, box[1].stop + pad)
    lethal = costmap.cost[i0:i1, j0:j1] == LETHAL
    if not lethal.any():
        d = np.full(lethal.shape, cap_m)
    else:
        d = np.minimum(ndimage.distance_transform_edt(~lethal) * costmap.res_m, cap_m)
    oi, oj = box[0].start - i0, box[1].start - j0
    return d[oi : oi + box[0].stop - box[0].start, oj : oj + box[1].stop - box[1].start].astype(np.float32)


def build_skeleton_graph(
    costmap: Costmap,
    md: MapData,
    component: int,
    cost_weight: float,
    unknown_penalty: float,
    clearance_weight: float = 0.0,
    clearance_ref_m: float = 1.5,
    need_clearance: bool = False,
) -> SkeletonGraph:
    box = md.box(component)
    comp = md.component_mask(component)
    t0 = time.perf_counter()
    skel = skeletonize(comp)
    skel_ms = elapsed_ms(t0)
    h, w = skel.shape
    nodes = np.flatnonzero(skel)  # raster order in the crop, which is also raster order in the map
    n = len(nodes)
    ii, jj = np.divmod(nodes, w)
    gi, gj = ii + box[0].start, jj + box[1].start
    at = gi * costmap.shape[1] + gj  # flat map index: 1-D takes instead of 2-D fancy indexing
    pen = penalty_table(cost_weight, unknown_penalty).take(costmap.cost.ravel().take(at))
    clear = None
    if need_clearance or clearance_weight > 0:
        clear = crop_clearance_m(costmap, box, max(clearance_ref_m, CLEARANCE_CAP_M))
        if clearance_weight > 0:
            # the crop is a view of the cost map's own field when it carries one (the same numbers)
            c = costmap.clearance_m.ravel().take(at) if costmap.clearance_m is not None else clear[ii, jj]
            pen = pen * (1.0 + clearance_weight * np.maximum(0.0, 1.0 - c / clearance_ref_m))
    graph = _neighbour_graph(nodes, ii, w, h, comp, pen, 0.5 * costmap.res_m)
    node_ij = np.column_stack([gi, gj]).astype(np.int64)
    mean_pen = float(pen.mean()) if n else 1.0
    return SkeletonGraph(box, skel, node_ij, graph, skel_ms, clear, mean_pen)


_DIRS = neighbour_offsets(both_ways=True)
_STEP = np.array([st for _, _, st in _DIRS])
_ORTH = {(di, dj): k for k, (di, dj, _) in enumerate(_DIRS) if not (di and dj)}
_CORNERS = [(k, _ORTH[(di, 0)], _ORTH[(0, dj)]) for k, (di, dj, _) in enumerate(_DIRS) if di and dj]
"""(diagonal direction, its two edge-adjacent directions): the corner rule's lookups."""


def _neighbour_graph(
    nodes: np.ndarray, ii: np.ndarray, w: int, h: int, comp: np.ndarray, pen: np.ndarray, half_res: float
) -> sparse.csr_matrix:
    """The 8-connected skeleton graph (no corner cutting) as CSR, both directions stored.

    ``nodes`` are the skeleton cells' flat indices in the (h, w) crop ``comp``, in raster order, ``ii`` their
    rows. Neighbours are looked up a direction at a time (contiguous rows) in an index table over the crop
    padded by one cell, so there are no bounds checks (the pad is never a node and never in the component,
    which makes the corner rule two lookups: a diagonal step needs one of its edge-adjacent cells in the
    component). Read node-major, the (8, n) table is in CSR order (directions in :func:`neighbour_offsets`
    order), so there is no COO sort; the weights are computed for the existing edges only: length times the
    mean of the two cells' penalties. ``np.take`` and shifts instead of fancy indexing and ``divmod``: this
    runs on every cold query (willow-full's 39,000 nodes: 2.5 -> 1.2 ms for this step, same graph)."""
    n = len(nodes)
    wp = w + 2
    size = (h + 2) * wp
    idx = np.full(size, -1, dtype=np.int32)
    flat = nodes + 2 * ii + (wp + 1)  # (i + 1) * wp + (j + 1)
    idx[flat] = np.arange(n, dtype=np.int32)
    comp_pad = np.zeros(size, dtype=bool)
    comp_pad.reshape(h + 2, wp)[1:-1, 1:-1] = comp
    nbr = np.empty((8, n), dtype=np.int32)
    inside = {}
    for k, (di, dj, _) in enumerate(_DIRS):
        off = flat + (di * wp + dj)
        np.take(idx, off, out=nbr[k])
        if not (di and dj):
            inside[k] = comp_pad.take(off)
    for k, a, b in _CORNERS:
        nbr[k][~(inside[a] | inside[b])] = -1
    counts = (nbr >= 0).sum(axis=0, dtype=np.int32)  # summing contiguous rows: 10x faster than node-major
    nbr = nbr.T.copy()
    valid = nbr >= 0
    sel = np.flatnonzero(valid)  # node-major: entry 8 * row + direction
    indices = nbr.ravel().take(sel)
    data = pen.take(sel >> 3)
    data += pen.take(indices)
    data *= (_STEP * half_res).take(sel & 7)
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(counts, out=indptr[1:])
    return sparse.csr_matrix((data, indices, indptr), shape=(n, n))


@dataclass(frozen=True)
class Tree:
    """Dijkstra from the virtual goal node ``n``: ``dist[k]`` is the cheapest skeleton path from node k to an
    exit candidate plus that candidate's line cost; ``pred`` leads toward the goal (``n`` after the exit)."""

    pred: np.ndarray
    dist: np.ndarray
    limit: float


def with_root(sg: SkeletonGraph, exits: np.ndarray, exit_cost: np.ndarray) -> sparse.csr_matrix:
    """The skeleton graph plus a virtual node ``n`` with edges to ``exits`` (costs ``exit_cost``).

    Only the virtual node's outgoing row is added (the search runs from it), so this is two array appends."""
    g = sg.graph
    n = g.shape[0]
    indptr = np.append(g.indptr, g.indptr[-1] + len(exits)).astype(np.int32, copy=False)
    indices = np.concatenate([g.indices, exits.astype(np.int32)])
    # csgraph treats an explicit 0 as "no edge": an exit seen from the goal at distance 0 still needs an edge
    data = np.concatenate([g.data, np.maximum(exit_cost, 1e-9)])
    return sparse.csr_matrix((data, indices, indptr), shape=(n + 1, n + 1))


def dijkstra_from_root(graph: sparse.csr_matrix, limit: float, total_weight: float) -> Tree:
    """Dijkstra from the last node (the virtual root), settling only nodes cheaper than ``limit``."""
    if limit >= total_weight:
        limit = math.inf
    root = graph.shape[0] - 1
    dist, pred = csgraph.dijkstra(graph, directed=True, indices=root, return_predecessors=True, limit=limit)
    return Tree(pred=pred, dist=dist, limit=limit)
