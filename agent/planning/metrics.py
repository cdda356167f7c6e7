"""Path quality figures: clearance from a Euclidean distance transform, cost along the path.

Figures are sampled along the polyline every quarter cell, so means are length-weighted."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from agent.planning.costmap import LETHAL, Costmap


def clearance_field_m(costmap: Costmap) -> np.ndarray:
    """Distance (metres, float64 H x W) from each cell centre to the nearest lethal cell centre."""
    lethal = costmap.cost == LETHAL
    if not lethal.any():
        return np.full(costmap.shape, np.inf)
    return ndimage.distance_transform_edt(~lethal) * costmap.res_m


def sample_cells(costmap: Costmap, path_xy_m: np.ndarray, step_cells: float = 0.25) -> np.ndarray:
    """(K, 2) [i, j] cells under points spaced ``step_cells`` apart along the path (clipped to the grid)."""
    uv = costmap.world_to_grid(path_xy_m)
    if len(uv) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pts = [uv[:1]]
    for a, b in zip(uv[:-1], uv[1:], strict=True):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step_cells)))
        t = np.arange(1, n + 1)[:, None] / n
        pts.append(a + t * (b - a))
    p = np.concatenate(pts)
    i = np.clip(np.floor(p[:, 1]).astype(np.int64), 0, costmap.shape[0] - 1)
    j = np.clip(np.floor(p[:, 0]).astype(np.int64), 0, costmap.shape[1] - 1)
    return np.column_stack([i, j])


@dataclass(frozen=True)
class PathStats:
    min_clearance_m: float
    mean_clearance_m: float
    max_cost: int
    mean_cost: float


def path_stats(costmap: Costmap, path_xy_m: np.ndarray, clearance_m: np.ndarray | None = None) -> PathStats:
    """Clearance (metres) and Nav2 cost along a path; NaNs for an empty path."""
    if len(path_xy_m) == 0:
        return PathStats(float("nan"), float("nan"), -1, float("nan"))
    if clearance_m is None:
        clearance_m = clearance_field_m(costmap)
    cells = sample_cells(costmap, path_xy_m)
    c = clearance_m[cells[:, 0], cells[:, 1]]
    k = costmap.cost[cells[:, 0], cells[:, 1]]
    return PathStats(float(c.min()), float(c.mean()), int(k.max()), float(k.mean()))
