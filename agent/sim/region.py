"""The success region of an episode: where the robot may Stop and succeed, in ground truth.

A traversable cell is in the region when, for some target instance, the cell centre is within the success
distance (horizontally, to the instance's footprint rectangle), and from the camera at that cell some interior
point of the instance is in unobstructed line of sight and inside the camera's reachable tilt range. SPL's
``l`` and DTG are fast-marching distances to this region, so a target behind a wall counts as far away.
"""

from __future__ import annotations

import math

import numpy as np

from agent.sim.occupancy import GeodesicField, OccupancyGrid, geodesic_field, main_component
from agent.sim.render import visible_from
from agent.sim.world import Scene

FOV_MARGIN_DEG = 4.0


def footprint_distance_m(x_m: float, y_m: float, rect: tuple[float, float, float, float]) -> float:
    """Horizontal distance from (x, y) to the rectangle (x0, y0, x1, y1); 0 inside."""
    dx = max(rect[0] - x_m, 0.0, x_m - rect[2])
    dy = max(rect[1] - y_m, 0.0, y_m - rect[3])
    return math.hypot(dx, dy)


def target_points(scene: Scene, instance_id: int) -> np.ndarray:
    """(9, 3) points inside the instance's bounds (centre and the corners of the bounds shrunk by 30%)."""
    lo, hi = scene.instance(instance_id).bounds()
    c = (lo + hi) / 2
    half = (hi - lo) / 2 * 0.7
    pts = [c]
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                pts.append(c + half * np.array([sx, sy, sz]))
    return np.asarray(pts, np.float64)


def success_region(
    scene: Scene,
    grid: OccupancyGrid,
    target_ids: list[int],
    *,
    success_distance_m: float,
    camera_height_m: float,
    vfov_deg: float,
    tilt_min_deg: float,
    tilt_max_deg: float,
) -> np.ndarray:
    """bool (H, W) mask of region cells (see the module docstring)."""
    arr = scene.render_arrays()
    comp = main_component(grid)
    xs, ys = grid.cell_centers()
    region = np.zeros(grid.traversable.shape, bool)
    lo_el = math.radians(tilt_min_deg - vfov_deg / 2 + FOV_MARGIN_DEG)
    hi_el = math.radians(tilt_max_deg + vfov_deg / 2 - FOV_MARGIN_DEG)
    for tid in target_ids:
        rect = scene.instance(tid).footprint()
        dx = np.maximum(np.maximum(rect[0] - xs, 0.0), xs - rect[2])
        dy = np.maximum(np.maximum(rect[1] - ys, 0.0), ys - rect[3])
        # the whole cell must be within the distance: the robot can be anywhere inside its cell
        near = comp & (np.hypot(dx, dy) <= success_distance_m - grid.res_m * 0.7072)
        ii, jj = np.nonzero(near)
        if ii.size == 0:
            continue
        eyes = np.stack([xs[ii, jj], ys[ii, jj], np.full(ii.size, camera_height_m)], axis=1)
        pts = target_points(scene, tid)
        ok = np.zeros(ii.size, bool)
        for p in pts:
            horiz = np.hypot(p[0] - eyes[:, 0], p[1] - eyes[:, 1])
            el = np.arctan2(p[2] - camera_height_m, np.maximum(horiz, 1e-6))
            cand = (~ok) & (el >= lo_el) & (el <= hi_el)
            if cand.any():
                vis = visible_from(
                    arr["lo"],
                    arr["hi"],
                    arr["inst"],
                    np.ascontiguousarray(eyes[cand]),
                    p[None, :].copy(),
                    tid,
                )
                idx = np.flatnonzero(cand)
                ok[idx[vis]] = True
        region[ii[ok], jj[ok]] = True
    return region


def region_field(scene: Scene, grid: OccupancyGrid, target_ids: list[int], **kw) -> GeodesicField:
    """Geodesic distance field to the success region of ``target_ids``."""
    return geodesic_field(grid, success_region(scene, grid, target_ids, **kw))
