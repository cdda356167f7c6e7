"""Frames rendered by the real simulator, looking at a small object from nearby (for end-to-end tests)."""

from __future__ import annotations

import functools
import math

import numpy as np

from agent.geometry import Pose2D
from agent.sim import Frame, SimConfig, SimEnv, generate_scene


@functools.lru_cache(maxsize=4)
def frame_facing_object(seed: int = 3, width: int = 160, height: int = 120) -> tuple[Frame, str]:
    """A frame from a free pose 0.8-2 m from a non-hidden small object, facing it; and its category."""
    scene = generate_scene(seed)
    cfg = SimConfig(width=width, height=height)
    env: SimEnv | None = None
    for obj in scene.objects():
        if obj.hidden or obj.structural:
            continue
        x0, y0, x1, y1 = obj.footprint()
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        for r in (1.0, 1.5, 0.8, 2.0):
            for k in range(12):
                a = 2 * math.pi * k / 12
                sx, sy = cx + r * math.cos(a), cy + r * math.sin(a)
                if env is None:
                    env = SimEnv(scene, cfg, start=_any_free(scene, cfg))
                if not env.grid.is_traversable(sx, sy):
                    continue
                yaw = math.atan2(cy - sy, cx - sx)
                tilt = -math.atan2(cfg.camera_height_m - obj.bounds()[1][2], r)
                frame = env.reset(Pose2D(sx, sy, yaw), start_tilt_rad=tilt)
                if int((frame.instance_ids == obj.id).sum()) >= 30:
                    return frame, obj.category
    raise RuntimeError(f"no view of a small object found in scene {seed}")


def _any_free(scene, cfg: SimConfig) -> Pose2D:
    from agent.sim import build_occupancy

    grid = build_occupancy(scene, cfg.agent_radius_m)
    xs, ys = grid.cell_centers()
    for x, y in zip(np.ravel(xs), np.ravel(ys), strict=True):
        if grid.is_traversable(float(x), float(y)):
            return Pose2D(float(x), float(y), 0.0)
    raise RuntimeError("scene has no free cell")
