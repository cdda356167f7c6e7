"""``--viz``: a top-down PNG per episode (rooms, furniture, objects, start, targets, trajectory, success region)
and a contact sheet of first-person frames."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from agent.sim.catalog import PALETTE
from agent.sim.episodes import Episode
from agent.sim.occupancy import GeodesicField, OccupancyGrid
from agent.sim.world import Scene

PX_PER_M = 60
ROOM_COLORS = {
    "Kitchen": (250, 235, 200),
    "LivingRoom": (215, 240, 215),
    "Bedroom": (220, 225, 250),
    "Bathroom": (200, 240, 245),
    "Office": (245, 220, 235),
    "DiningRoom": (245, 245, 205),
    "Hallway": (225, 225, 225),
}


def _px(x_m: float, y_m: float, h_px: int, pad: int) -> tuple[int, int]:
    return int(round(pad + x_m * PX_PER_M)), int(round(h_px - pad - y_m * PX_PER_M))


def top_down(
    ep: Episode, scene: Scene, grid: OccupancyGrid, field: GeodesicField, trajectory: list
) -> np.ndarray:
    """RGB uint8 image of the episode seen from above (map +x right, +y up)."""
    pad = 20
    w = int(scene.width_m * PX_PER_M) + 2 * pad
    h = int(scene.depth_m * PX_PER_M) + 2 * pad + 24
    img = np.full((h, w, 3), 255, np.uint8)
    hh = h - 24
    for r in scene.rooms:
        a, b = _px(r.x0, r.y1, hh, pad), _px(r.x1, r.y0, hh, pad)
        cv2.rectangle(img, a, b, ROOM_COLORS.get(r.room_type, (230, 230, 230)), -1)
    # success region, translucent green, from the grid
    xs, ys = grid.cell_centers()
    reg = field.goal
    overlay = img.copy()
    for i, j in zip(*np.nonzero(reg), strict=True):
        c = _px(xs[i, j], ys[i, j], hh, pad)
        cv2.circle(overlay, c, 2, (60, 200, 60), -1)
    img = cv2.addWeighted(overlay, 0.5, img, 0.5, 0)
    for inst in scene.instances:
        if inst.kind == "wall":
            for p in inst.parts:
                if p.lo[2] > 0.5:
                    continue
                cv2.rectangle(
                    img, _px(p.lo[0], p.hi[1], hh, pad), _px(p.hi[0], p.lo[1], hh, pad), (60, 60, 60), -1
                )
    for f in scene.furniture():
        x0, y0, x1, y1 = f.footprint()
        cv2.rectangle(img, _px(x0, y1, hh, pad), _px(x1, y0, hh, pad), (150, 150, 150), -1)
        cv2.rectangle(img, _px(x0, y1, hh, pad), _px(x1, y0, hh, pad), (90, 90, 90), 1)
        cx, cy = _px((x0 + x1) / 2, (y0 + y1) / 2, hh, pad)
        cv2.putText(img, f.category, (cx - 20, cy + 3), cv2.FONT_HERSHEY_PLAIN, 0.7, (20, 20, 20), 1)
    for o in scene.objects():
        c = o.center()
        col = PALETTE.get(o.attributes.get("color", "gray"), (128, 128, 128))
        cv2.circle(img, _px(c[0], c[1], hh, pad), 3, col, -1)
        cv2.circle(img, _px(c[0], c[1], hh, pad), 3, (0, 0, 0), 1)
    for tid in ep.target_ids:
        c = scene.instance(tid).center()
        cv2.circle(img, _px(c[0], c[1], hh, pad), 9, (220, 0, 0), 2)
    for r in scene.rooms:
        cv2.putText(
            img,
            r.room_type,
            _px(r.x0 + 0.1, r.y1 - 0.3, hh, pad),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (40, 40, 120),
            1,
        )
    pts = np.array([_px(x, y, hh, pad) for x, y, _ in trajectory], np.int32)
    if len(pts) > 1:
        cv2.polylines(img, [pts], False, (30, 60, 230), 2)
    sx, sy = _px(ep.start_x_m, ep.start_y_m, hh, pad)
    cv2.circle(img, (sx, sy), 6, (255, 160, 0), -1)
    ex = (int(sx + 14 * math.cos(ep.start_yaw_rad)), int(sy - 14 * math.sin(ep.start_yaw_rad)))
    cv2.line(img, (sx, sy), ex, (255, 160, 0), 2)
    if len(pts):
        cv2.drawMarker(img, tuple(int(v) for v in pts[-1]), (0, 0, 0), cv2.MARKER_CROSS, 12, 2)
    label = f"{ep.episode_id}  target: {ep.description or ep.target_category}"
    cv2.putText(img, label[:110], (4, h - 8), cv2.FONT_HERSHEY_PLAIN, 0.9, (0, 0, 0), 1)
    return img


def contact_sheet(frames: list[np.ndarray], cols: int = 4, max_frames: int = 16) -> np.ndarray:
    if len(frames) > max_frames:
        idx = np.linspace(0, len(frames) - 1, max_frames).round().astype(int)
        frames = [frames[i] for i in idx]
    h, w = frames[0].shape[:2]
    rows = int(math.ceil(len(frames) / cols))
    sheet = np.zeros((rows * h, cols * w, 3), np.uint8)
    for k, f in enumerate(frames):
        r, c = divmod(k, cols)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = f
    return sheet


def write_viz(
    out_dir: str,
    ep: Episode,
    scene: Scene,
    grid: OccupancyGrid,
    field: GeodesicField,
    rec: dict,
    frames: list[np.ndarray],
) -> None:
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    stem = ep.episode_id.replace(":", "_")
    img = top_down(ep, scene, grid, field, rec["trajectory"])
    verdict = "SUCCESS" if rec["success"] else f"fail: {rec['stop_reason']}"
    cv2.putText(
        img,
        verdict,
        (4, 14),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        (0, 120, 0) if rec["success"] else (200, 0, 0),
        1,
    )
    cv2.imwrite(str(d / f"{stem}_topdown.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if frames:
        cv2.imwrite(str(d / f"{stem}_frames.png"), cv2.cvtColor(contact_sheet(frames), cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(d / f"{stem}_last.png"), cv2.cvtColor(frames[-1], cv2.COLOR_RGB2BGR))
