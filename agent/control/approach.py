"""Where to stand to look at a target candidate: the nearest known-free cell with room for the robot.

A candidate's position is the median of its detected points, so it sits on the object, on obstacle cells. The
default approach plans to any cell within ``NavConfig.approach_tolerance_m`` of it; with unknown space
traversable, the nearest such cell is often *behind* the object (a sofa against a wall, a mug at the back of a
counter), and the plan then leads around the house through unknown space. ``approach_point`` instead picks a
cell the map already knows is free, with the planner's clearance, close to the candidate and on the robot's
side of it (``NavConfig.approach_known_free_m``, off by default; only for confirmed candidates: unconfirmed
ones keep the approach the validator's views were measured with).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from agent.mapping import SemanticMap

FACING_COS = 0.5
"""Cells within 60 degrees of the object-to-robot direction count as the robot's side."""
STAND_TOLERANCE_M = 0.15
"""Planner goal tolerance at the standing point: the cell was chosen, so arrive at it (about 3 cells)."""
MOVE_STAND_M = 0.3
"""Re-aim the goal when the standing point moves more than this as the map grows (less would replan for
every cell-sized shift)."""


def approach_point(
    m: SemanticMap,
    xy_m: tuple[float, float],
    radius_m: float,
    clearance_m: float,
    robot_xy_m: tuple[float, float] | None = None,
) -> tuple[float, float] | None:
    """The centre (map frame, m) of a known-free cell within ``radius_m`` of ``xy_m`` whose distance to the
    nearest obstacle cell is more than ``clearance_m``; None if there is none.

    Known free: explored or visited and not an obstacle. The cell is the one nearest ``xy_m`` among those on
    the robot's side of it (within 60 degrees of the direction to ``robot_xy_m``, when given and when there
    are any), not one seen over or past the object. The robot's distance is no part of the choice: any pull
    toward the robot would put the point at the edge of ``radius_m``, too far to stop."""
    res = m.res_m
    h, w = m.shape
    ci, cj = m.world_to_cell(*xy_m)
    k = int(math.ceil(radius_m / res))
    pad = int(math.ceil(clearance_m / res)) + 1
    # the window around the candidate, padded so obstacles just outside it still count for clearance
    i0, i1 = max(0, ci - k - pad), min(h, ci + k + pad + 1)
    j0, j1 = max(0, cj - k - pad), min(w, cj + k + pad + 1)
    if i0 >= i1 or j0 >= j1:
        return None
    obstacle = m.obstacle[i0:i1, j0:j1]
    known = (m.explored[i0:i1, j0:j1] | m.visited[i0:i1, j0:j1]) & ~obstacle
    if not known.any():
        return None
    # distance (cells) from each cell to the nearest obstacle cell of the window
    clear_cells = cv2.distanceTransform((~obstacle).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    ii, jj = np.nonzero(known & (clear_cells * res > clearance_m))
    if ii.size == 0:
        return None
    xs, ys = m.grid.cell_to_world(ii + i0, jj + j0)
    d = np.hypot(xs - xy_m[0], ys - xy_m[1])
    ok = d <= radius_m
    if robot_xy_m is not None:
        rx, ry = robot_xy_m[0] - xy_m[0], robot_xy_m[1] - xy_m[1]
        cos = ((xs - xy_m[0]) * rx + (ys - xy_m[1]) * ry) / np.maximum(d * math.hypot(rx, ry), 1e-9)
        facing = ok & (cos >= FACING_COS)
        if facing.any():
            ok = facing
    if not ok.any():
        return None
    best = int(np.argmin(np.where(ok, d, np.inf)))
    return float(xs[best]), float(ys[best])
