"""Analytic depth images of simple worlds (floor plane + axis-aligned walls), for mapping tests and benches."""

from __future__ import annotations

import numpy as np

from agent.geometry import CameraIntrinsics, CameraPose


def rays_map(intr: CameraIntrinsics, cam: CameraPose) -> tuple[np.ndarray, np.ndarray]:
    """Per-pixel unit-less ray directions in the map frame (H, W, 3) whose optical z component is 1."""
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    d_o = np.stack([(u + 0.5 - intr.cx) / intr.fx, (v + 0.5 - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1)
    return d_o @ cam.R_map_optical().T, d_o


def render_depth(
    intr: CameraIntrinsics,
    cam: CameraPose,
    walls_x_m: list[float] = (),  # type: ignore[assignment]
    walls_y_m: list[float] = (),  # type: ignore[assignment]
    wall_height_m: float = 2.5,
    max_depth_m: float = 20.0,
) -> np.ndarray:
    """Depth (metres along the optical axis) of a floor at z=0 and infinite walls x = c or y = c."""
    d_map, _ = rays_map(intr, cam)
    o = cam.t_map_optical()
    t_best = np.full(d_map.shape[:2], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[2] / d_map[..., 2]
        t_best = np.where((t > 0) & np.isfinite(t), np.minimum(t_best, t), t_best)
        for axis, planes in ((0, walls_x_m), (1, walls_y_m)):
            for c in planes:
                t = (c - o[axis]) / d_map[..., axis]
                z = o[2] + t * d_map[..., 2]
                ok = (t > 0) & np.isfinite(t) & (z >= 0) & (z <= wall_height_m)
                t_best = np.where(ok, np.minimum(t_best, t), t_best)
    # t multiplies a direction whose optical z is 1, so t is the optical depth
    depth = np.where(np.isfinite(t_best) & (t_best <= max_depth_m), t_best, 0.0)
    return depth.astype(np.float32)
