"""Grid helpers shared by the planners: segment rasterisation, line of sight, components, cell penalties.

Moves between cells are 8-connected without corner cutting: a diagonal step is allowed only when at least one
of the two edge-adjacent cells it passes is traversable. Under that rule the reachable set is exactly the
4-connected component, which is also what scikit-fmm propagates through, so every planner agrees on
"connected"."""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from agent.planning.costmap import NO_INFORMATION

FOUR = ndimage.generate_binary_structure(2, 1)


def segment_cells(p0_uv: np.ndarray, p1_uv: np.ndarray) -> np.ndarray:
    """Cells (K, 2) [i, j] whose interior the segment p0 -> p1 crosses, in order (grid units: u=col, v=row).

    Exact supercover: the segment is split where it crosses grid lines and each piece's midpoint names its
    cell. A crossing exactly through a grid corner skips the two cells that touch it only at that point."""
    u0, v0 = float(p0_uv[0]), float(p0_uv[1])
    u1, v1 = float(p1_uv[0]), float(p1_uv[1])
    du, dv = u1 - u0, v1 - v0
    ts = [np.array([0.0, 1.0])]
    if du != 0.0:
        ks = np.arange(math.floor(min(u0, u1)) + 1, math.ceil(max(u0, u1)))
        ts.append((ks - u0) / du)
    if dv != 0.0:
        ks = np.arange(math.floor(min(v0, v1)) + 1, math.ceil(max(v0, v1)))
        ts.append((ks - v0) / dv)
    t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
    tm = (t[:-1] + t[1:]) * 0.5 if len(t) > 1 else t
    i = np.floor(v0 + tm * dv).astype(np.int64)
    j = np.floor(u0 + tm * du).astype(np.int64)
    cells = np.column_stack([i, j])
    if len(cells) > 1:  # drop repeats from crossings that land on an already-counted cell
        keep = np.ones(len(cells), dtype=bool)
        keep[1:] = np.any(cells[1:] != cells[:-1], axis=1)
        cells = cells[keep]
    return cells


def cells_clear(trav: np.ndarray, cells: np.ndarray) -> bool:
    """True when every cell is in bounds and traversable and no diagonal step in the chain cuts a corner."""
    if len(cells) == 0:
        return True
    i, j = cells[:, 0], cells[:, 1]
    h, w = trav.shape
    if i.min() < 0 or j.min() < 0 or i.max() >= h or j.max() >= w:
        return False
    if not trav[i, j].all():
        return False
    if len(cells) > 1:
        di, dj = np.diff(i), np.diff(j)
        diag = (di != 0) & (dj != 0)
        if diag.any():
            a_i, a_j = i[:-1][diag], j[:-1][diag]
            ok = trav[a_i + di[diag], a_j] | trav[a_i, a_j + dj[diag]]
            if not ok.all():
                return False
    return True


def line_of_sight(trav: np.ndarray, p0_uv: np.ndarray, p1_uv: np.ndarray) -> bool:
    """True when the straight segment between two grid points stays inside the traversable set."""
    return cells_clear(trav, segment_cells(p0_uv, p1_uv))


def label_components(trav: np.ndarray) -> np.ndarray:
    """4-connected component labels (int32, 0 = not traversable)."""
    labels, _ = ndimage.label(trav, structure=FOUR)
    return labels.astype(np.int32, copy=False)


def cell_penalty(cost: np.ndarray, cost_weight: float, unknown_cost: int) -> np.ndarray:
    """Multiplier (>= 1) on the length of a step through a cell: ``1 + cost_weight * c / 252``.

    Unknown cells (255) count as ``unknown_cost``, so paths may enter unexplored space at a high price."""
    c = cost.astype(np.float64)
    c[cost == NO_INFORMATION] = float(unknown_cost)
    return 1.0 + cost_weight * np.minimum(c, 253.0) / 252.0


def neighbour_offsets() -> list[tuple[int, int, float]]:
    """Half of the 8-neighbourhood (each undirected edge once): (di, dj, step length in cells)."""
    s2 = math.sqrt(2.0)
    return [(0, 1, 1.0), (1, 0, 1.0), (1, 1, s2), (1, -1, s2)]


def endpoint_cell(costmap_shape: tuple[int, int], uv: np.ndarray) -> tuple[int, int] | None:
    """The cell containing grid point ``uv``, or None when it lies outside the grid."""
    i, j = math.floor(float(uv[1])), math.floor(float(uv[0]))
    if 0 <= i < costmap_shape[0] and 0 <= j < costmap_shape[1]:
        return (i, j)
    return None


def string_pull(trav: np.ndarray, pts_uv: np.ndarray, max_skip: int = 256) -> np.ndarray:
    """Drop intermediate points of a connected polyline wherever a straight segment stays traversable.

    Greedy: from each kept point, jump to the farthest later point (at most ``max_skip`` ahead) that it sees,
    found by doubling then bisection, so a path of N points costs O(N/jump * log(max_skip)) line checks."""
    n = len(pts_uv)
    if n <= 2:
        return pts_uv
    keep = [0]
    a = 0
    while a < n - 1:
        lo = a + 1  # always visible: consecutive points are connected
        step = 1
        hi = None
        while True:
            cand = min(a + step * 2, n - 1, a + max_skip)
            if cand <= lo:
                break
            if line_of_sight(trav, pts_uv[a], pts_uv[cand]):
                lo = cand
                if cand == n - 1 or cand == a + max_skip:
                    break
                step *= 2
            else:
                hi = cand
                break
        if hi is not None:
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if line_of_sight(trav, pts_uv[a], pts_uv[mid]):
                    lo = mid
                else:
                    hi = mid
        keep.append(lo)
        a = lo
    return pts_uv[keep]
