"""Draw a cost map, a skeleton and a path to a PNG (map frame: +x right, +y up in the image)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from agent.planning.costmap import INSCRIBED, LETHAL, NO_INFORMATION, Costmap

# BGR colours
_SKELETON = (230, 160, 40)
_PATH = (30, 30, 220)
_START = (40, 170, 40)
_GOAL = (200, 60, 170)


def draw_plan(
    costmap: Costmap,
    path_xy_m: np.ndarray,
    start_xy_m: tuple[float, float],
    goal_xy_m: tuple[float, float],
    skeleton: np.ndarray | None = None,
    min_side_px: int = 800,
) -> np.ndarray:
    """BGR uint8 image: free white, inflation shaded, lethal black, unknown grey, skeleton, path, start, goal."""
    c = costmap.cost
    shade = 255 - (c.astype(np.float64) / INSCRIBED * 150).astype(np.uint8)
    img = np.dstack([shade] * 3)
    img[c == INSCRIBED] = (150, 150, 190)
    img[c == NO_INFORMATION] = (170, 170, 170)
    img[c == LETHAL] = (0, 0, 0)
    if skeleton is not None:
        img[skeleton] = _SKELETON
    scale = max(1, int(np.ceil(min_side_px / max(c.shape))))
    img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)

    def px(xy: np.ndarray) -> np.ndarray:
        uv = costmap.world_to_grid(xy) * scale
        return np.column_stack([uv[:, 0], img.shape[0] - uv[:, 1]])  # image rows grow downward

    img = np.ascontiguousarray(img[::-1])
    if len(path_xy_m) > 1:
        pts = np.round(px(path_xy_m)).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], isClosed=False, color=_PATH, thickness=max(1, scale), lineType=cv2.LINE_AA)
    rad = max(4, 3 * scale)
    for xy, col in ((start_xy_m, _START), (goal_xy_m, _GOAL)):
        p = np.round(px(np.asarray([xy]))).astype(int)[0]
        cv2.circle(img, (int(p[0]), int(p[1])), rad, col, thickness=-1, lineType=cv2.LINE_AA)
    return img


def save_png(path: str | Path, img_bgr: np.ndarray) -> None:
    if not cv2.imwrite(str(path), img_bgr):
        raise OSError(f"cannot write PNG {path}")
