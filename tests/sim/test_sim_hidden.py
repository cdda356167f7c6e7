"""Hidden placements are visible from near, looking down, and not from across the room."""

from __future__ import annotations

import math

import numpy as np

from agent.geometry import CameraPose
from agent.sim import SimConfig, generate_scene
from agent.sim.occupancy import build_occupancy, main_component
from agent.sim.render import render

K_PIXELS = 10  # the success rule's k at 640x480
TILTS_DEG = (0.0, -30.0, -60.0)


def _seen_fractions(hidden: bool, n_scenes: int = 10, views: int = 3) -> dict[str, float]:
    cfg = SimConfig(width=640, height=480, hfov_deg=90.0)
    intr = cfg.intrinsics()
    rng = np.random.default_rng(0)
    seen: dict[str, list[bool]] = {"near": [], "far": []}
    for seed in range(n_scenes):
        scene = generate_scene(seed)
        arr = scene.render_arrays()
        grid = build_occupancy(scene, cfg.agent_radius_m)
        comp = main_component(grid)
        xs, ys = grid.cell_centers()
        cx, cy = xs[comp], ys[comp]
        objs = [o for o in scene.objects() if o.hidden == hidden and o.receptacle_id >= 0]
        for o in objs[:3]:
            x0, y0, x1, y1 = o.footprint()
            lo, hi = o.bounds()
            c = (lo + hi) / 2
            d = np.hypot(
                np.maximum(np.maximum(x0 - cx, 0), cx - x1), np.maximum(np.maximum(y0 - cy, 0), cy - y1)
            )
            for band, (d0, d1) in {"near": (0.3, 1.0), "far": (2.5, 4.0)}.items():
                idx = np.flatnonzero((d >= d0) & (d < d1))
                for i in rng.choice(idx, size=min(views, idx.size), replace=False):
                    yaw = math.atan2(c[1] - cy[i], c[0] - cx[i])
                    best = 0
                    for t in TILTS_DEG:
                        cam = CameraPose(
                            float(cx[i]), float(cy[i]), yaw, cfg.camera_height_m, math.radians(t)
                        )
                        best = max(best, int((render(arr, cam, intr)[2] == o.id).sum()))
                    seen[band].append(best >= K_PIXELS)
    assert len(seen["near"]) >= 12 and len(seen["far"]) >= 12, "too few hidden objects to judge"
    return {k: float(np.mean(v)) for k, v in seen.items()}


def test_hidden_objects_show_from_near_but_rarely_from_across_the_room():
    hid = _seen_fractions(hidden=True)
    on = _seen_fractions(hidden=False)
    assert hid["near"] >= 0.5, hid
    assert hid["far"] <= 0.25, hid
    # the baseline shows the far views are not simply blocked by walls: objects on furniture show from there
    assert on["far"] >= hid["far"] + 0.2, (on, hid)
