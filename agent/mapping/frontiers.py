"""Frontiers: known-free cells that touch unknown space, clustered into connected components.

The frontier mask is a layer of the map itself (so it grows with it) and is recomputed only inside the box of
cells that changed since the last update, padded by one cell (a cell's frontier state depends on its 4
neighbours). Clustering (8-connected components) then runs over the whole mask, which is cheap next to the
per-cell test because the mask is sparse.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import label

from agent.mapping.semantic_map import SemanticMap

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True, slots=True)
class Frontier:
    """One frontier cluster."""

    frontier_id: int
    """Index within this update (ids are not stable across updates)."""
    cells_ij: np.ndarray
    """(N, 2) int rows/cols of the cluster's cells."""
    centroid_xy_m: tuple[float, float]
    """Mean of the cells' centres, map frame."""
    goal_xy_m: tuple[float, float]
    """The cluster cell nearest the centroid: a reachable point on the frontier itself."""

    @property
    def size_cells(self) -> int:
        return int(self.cells_ij.shape[0])


@dataclass(frozen=True, slots=True)
class FrontierConfig:
    min_size_cells: int = 8
    """Clusters smaller than this (8 cells = 40 cm of boundary at 5 cm) are noise, not openings."""


def frontier_mask(known_free: np.ndarray, unknown: np.ndarray) -> np.ndarray:
    """Free cells with at least one 4-neighbour unknown. Edges of the array count as known."""
    nb = np.zeros_like(unknown)
    nb[1:, :] |= unknown[:-1, :]
    nb[:-1, :] |= unknown[1:, :]
    nb[:, 1:] |= unknown[:, :-1]
    nb[:, :-1] |= unknown[:, 1:]
    return known_free & nb


class FrontierTracker:
    """Keeps the map's ``frontier`` layer current and extracts clusters from it."""

    def __init__(self, semantic_map: SemanticMap, config: FrontierConfig | None = None):
        self.map = semantic_map
        self.config = config or FrontierConfig()
        self.map.grid.add_layer("frontier", np.bool_)
        self.cells_recomputed = 0
        self._full = True

    @property
    def mask(self) -> np.ndarray:
        return self.map.grid.layers["frontier"]

    def _refresh(self) -> None:
        m = self.map
        h, w = m.shape
        box = m.take_dirty()
        if self._full:
            box, self._full = (0, h, 0, w), False
        if box is None:
            return
        i0, i1, j0, j1 = max(0, box[0] - 1), min(h, box[1] + 1), max(0, box[2] - 1), min(w, box[3] + 1)
        # read one more ring so the neighbour test at the box edge sees the true neighbours
        r0, r1, c0, c1 = max(0, i0 - 1), min(h, i1 + 1), max(0, j0 - 1), min(w, j1 + 1)
        obst = m.obstacle[r0:r1, c0:c1]
        seen = m.explored[r0:r1, c0:c1] | m.visited[r0:r1, c0:c1]
        free = seen & ~obst
        unknown = ~(seen | obst)
        fm = frontier_mask(free, unknown)
        self.mask[i0:i1, j0:j1] = fm[i0 - r0 : i1 - r0, j0 - c0 : j1 - c0]
        self.cells_recomputed += (i1 - i0) * (j1 - j0)

    def update(self) -> list[Frontier]:
        """Refresh the mask where the map changed and return clusters of at least ``min_size_cells``."""
        self._refresh()
        mask = self.mask
        ii, jj = np.nonzero(mask)
        if ii.size == 0:
            return []
        # label only the bounding box of frontier cells
        bi0, bi1, bj0, bj1 = int(ii.min()), int(ii.max()) + 1, int(jj.min()), int(jj.max()) + 1
        lab, n = label(mask[bi0:bi1, bj0:bj1], structure=_EIGHT)
        ids = lab[ii - bi0, jj - bj0]
        sizes = np.bincount(ids, minlength=n + 1)
        order = np.argsort(ids, kind="stable")
        ids_s, ii_s, jj_s = ids[order], ii[order], jj[order]
        bounds = np.searchsorted(ids_s, np.arange(1, n + 2))
        out: list[Frontier] = []
        for k in range(1, n + 1):
            if sizes[k] < self.config.min_size_cells:
                continue
            a, b = bounds[k - 1], bounds[k]
            cells = np.stack([ii_s[a:b], jj_s[a:b]], axis=1)
            xs, ys = self.map.grid.cell_to_world(cells[:, 0], cells[:, 1])
            cx, cy = float(xs.mean()), float(ys.mean())
            near = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
            out.append(Frontier(len(out), cells, (cx, cy), (float(xs[near]), float(ys[near]))))
        return out

    def recompute_all(self) -> None:
        """Force a full recomputation on the next update (e.g. after external edits of the map)."""
        self._full = True
