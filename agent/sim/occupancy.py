"""Ground-truth occupancy on a 5 cm grid, agent-radius inflation, and geodesic distance fields (FMM).

Cell ``[i, j]`` has its centre at ``(x0 + (j + 0.5) res, y0 + (i + 0.5) res)`` (ROS OccupancyGrid order).
A box is an obstacle when it reaches into the robot's body height ``[OBSTACLE_Z_MIN_M, OBSTACLE_Z_MAX_M]``;
the floor, the ceiling and wall-hung objects above that band are not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfmm
from scipy import ndimage

from agent.sim.world import Scene

RES_M = 0.05
AGENT_RADIUS_M = 0.18
OBSTACLE_Z_MIN_M = 0.02
OBSTACLE_Z_MAX_M = 1.2
MARGIN_M = 0.1


@dataclass(slots=True)
class OccupancyGrid:
    """Obstacles and traversable cells for a robot of ``radius_m``."""

    occupied: np.ndarray
    """bool (H, W): a box, or outside the apartment."""
    traversable: np.ndarray
    """bool (H, W): the robot's centre may be here (free and at least ``radius_m`` from any obstacle)."""
    res_m: float
    origin_xy_m: tuple[float, float]
    radius_m: float

    def world_to_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        j = int(np.floor((x_m - self.origin_xy_m[0]) / self.res_m))
        i = int(np.floor((y_m - self.origin_xy_m[1]) / self.res_m))
        return i, j

    def cell_to_world(self, i: int, j: int) -> tuple[float, float]:
        return (self.origin_xy_m[0] + (j + 0.5) * self.res_m, self.origin_xy_m[1] + (i + 0.5) * self.res_m)

    def in_bounds(self, i: int, j: int) -> bool:
        return 0 <= i < self.occupied.shape[0] and 0 <= j < self.occupied.shape[1]

    def is_traversable(self, x_m: float, y_m: float) -> bool:
        i, j = self.world_to_cell(x_m, y_m)
        return self.in_bounds(i, j) and bool(self.traversable[i, j])

    def cell_centers(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y) arrays (H, W) of cell-centre coordinates, metres."""
        h, w = self.occupied.shape
        xs = self.origin_xy_m[0] + (np.arange(w) + 0.5) * self.res_m
        ys = self.origin_xy_m[1] + (np.arange(h) + 0.5) * self.res_m
        return np.meshgrid(xs, ys)


def build_occupancy(scene: Scene, radius_m: float = AGENT_RADIUS_M, res_m: float = RES_M) -> OccupancyGrid:
    """Rasterise every box that reaches into the robot's height band; inflate by ``radius_m``."""
    ox, oy = -MARGIN_M, -MARGIN_M
    w = int(np.ceil((scene.width_m + 2 * MARGIN_M) / res_m))
    h = int(np.ceil((scene.depth_m + 2 * MARGIN_M) / res_m))
    occ = np.ones((h, w), bool)
    for room in scene.rooms:  # inside rooms is free until a box says otherwise
        j0, j1 = _span(room.x0, room.x1, ox, res_m, w)
        i0, i1 = _span(room.y0, room.y1, oy, res_m, h)
        occ[i0:i1, j0:j1] = False
    arr = scene.render_arrays()
    lo, hi = arr["lo"], arr["hi"]
    for k in range(lo.shape[0]):
        if hi[k, 2] < OBSTACLE_Z_MIN_M or lo[k, 2] > OBSTACLE_Z_MAX_M:
            continue
        j0, j1 = _span(lo[k, 0], hi[k, 0], ox, res_m, w)
        i0, i1 = _span(lo[k, 1], hi[k, 1], oy, res_m, h)
        occ[i0:i1, j0:j1] = True
    dist_m = ndimage.distance_transform_edt(~occ) * res_m
    trav = dist_m > radius_m
    return OccupancyGrid(occ, trav, res_m, (ox, oy), radius_m)


def _span(a: float, b: float, origin: float, res: float, n: int) -> tuple[int, int]:
    """Cells overlapping [a, b] (a cell is covered when the box overlaps it by more than 1 mm)."""
    i0 = int(np.floor((a - origin + 1e-3) / res))
    i1 = int(np.ceil((b - origin - 1e-3) / res))
    return max(i0, 0), min(max(i1, i0), n)


def main_component(grid: OccupancyGrid) -> np.ndarray:
    """bool (H, W): the largest 4-connected traversable component."""
    lab, n = ndimage.label(grid.traversable)
    if n == 0:
        return np.zeros_like(grid.traversable)
    sizes = np.bincount(lab.ravel())
    sizes[0] = 0
    return lab == int(np.argmax(sizes))


@dataclass(slots=True)
class GeodesicField:
    """Geodesic distance (metres) from every traversable cell to a goal region; ``inf`` where unreachable."""

    dist_m: np.ndarray
    goal: np.ndarray
    """bool (H, W): the goal region cells."""
    grid: OccupancyGrid

    def at(self, x_m: float, y_m: float) -> float:
        i, j = self.grid.world_to_cell(x_m, y_m)
        if not self.grid.in_bounds(i, j):
            return float("inf")
        return float(self.dist_m[i, j])

    def in_goal(self, x_m: float, y_m: float) -> bool:
        i, j = self.grid.world_to_cell(x_m, y_m)
        return self.grid.in_bounds(i, j) and bool(self.goal[i, j])


def geodesic_field(grid: OccupancyGrid, goal: np.ndarray) -> GeodesicField:
    """Fast marching (skfmm) over traversable cells from ``goal`` (bool mask; non-traversable cells ignored)."""
    goal = goal & grid.traversable
    dist = np.full(goal.shape, np.inf)
    if not goal.any():
        return GeodesicField(dist, goal, grid)
    phi = np.where(goal, -1.0, 1.0)
    phi = np.ma.MaskedArray(phi, mask=~grid.traversable)
    d = skfmm.distance(phi, dx=grid.res_m)
    vals = np.ma.filled(d.astype(float), np.inf)
    vals = np.where(goal, 0.0, np.maximum(vals, 0.0))  # distance to the region's boundary
    # skfmm masks cells it cannot reach; the component test makes that explicit and robust
    lab, _ = ndimage.label(grid.traversable)
    reach = np.isin(lab, np.unique(lab[goal]))
    dist = np.where(grid.traversable & reach, vals, np.inf)
    return GeodesicField(dist, goal, grid)
