"""Image helpers shared by all backends: accepting a Frame or an array, boxes, crops, JPEG, latency."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import cv2
import numpy as np

Box = tuple[float, float, float, float]


def rgb_of(image: Any) -> np.ndarray:
    """The uint8 (H, W, 3) RGB array of an ndarray or of anything with an ``rgb`` attribute (a Frame)."""
    arr = getattr(image, "rgb", image)
    if not isinstance(arr, np.ndarray):
        raise TypeError(f"expected an RGB uint8 ndarray or a Frame, got {type(image).__name__}")
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise ValueError(f"image should be uint8 of shape (H, W, 3), got {arr.dtype} {arr.shape}")
    return arr


def clip_box(box: Box | np.ndarray, width: int, height: int) -> Box:
    """Clip an xyxy pixel box to ``[0, width] x [0, height]`` and order its corners."""
    x0, y0, x1, y1 = (float(v) for v in box)
    if not all(np.isfinite([x0, y0, x1, y1])):
        raise ValueError(f"box has non-finite coordinates: {box}")
    x0, x1 = sorted((x0, x1))
    y0, y1 = sorted((y0, y1))
    return (
        min(max(x0, 0.0), float(width)),
        min(max(y0, 0.0), float(height)),
        min(max(x1, 0.0), float(width)),
        min(max(y1, 0.0), float(height)),
    )


def box_area(box: Box) -> float:
    return max(0.0, box[2] - box[0]) * max(0.0, box[3] - box[1])


def box_iou(a: Box, b: Box) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = box_area(a) + box_area(b) - inter
    return inter / union if union > 0 else 0.0


def box_slices(box: Box, width: int, height: int, margin_frac: float = 0.0) -> tuple[slice, slice]:
    """Integer row/column slices covering ``box`` grown by ``margin_frac`` of its size, at least 1 px."""
    x0, y0, x1, y1 = clip_box(box, width, height)
    mx, my = (x1 - x0) * margin_frac, (y1 - y0) * margin_frac
    c0 = int(np.floor(max(0.0, x0 - mx)))
    r0 = int(np.floor(max(0.0, y0 - my)))
    c1 = int(np.ceil(min(float(width), x1 + mx)))
    r1 = int(np.ceil(min(float(height), y1 + my)))
    c0 = min(c0, width - 1)
    r0 = min(r0, height - 1)
    return slice(r0, max(r1, r0 + 1)), slice(c0, max(c1, c0 + 1))


def crop_rgb(rgb: np.ndarray, box: Box, margin_frac: float = 0.15) -> np.ndarray:
    rows, cols = box_slices(box, rgb.shape[1], rgb.shape[0], margin_frac)
    return np.ascontiguousarray(rgb[rows, cols])


def draw_box(rgb: np.ndarray, box: Box, color_rgb: tuple[int, int, int] = (255, 0, 0)) -> np.ndarray:
    """A copy of ``rgb`` with ``box`` outlined, the "highlighted region" a validator is asked about."""
    out = rgb.copy()
    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = clip_box(box, w, h)
    thickness = max(2, round(min(h, w) / 160))
    p0 = (int(round(x0)), int(round(y0)))
    p1 = (int(round(min(x1, w - 1))), int(round(min(y1, h - 1))))
    cv2.rectangle(out, p0, p1, color_rgb, thickness)
    return out


def encode_jpeg(rgb: np.ndarray, quality: int = 85) -> bytes:
    """JPEG bytes of an RGB uint8 image (cv2 wants BGR)."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"JPEG encoding failed for an image of shape {rgb.shape}")
    return buf.tobytes()


class LatencyLog:
    """The most recent per-call wall times of one backend, milliseconds."""

    def __init__(self, maxlen: int = 10_000) -> None:
        self._ms: deque[float] = deque(maxlen=maxlen)
        self.last_ms = 0.0

    @contextmanager
    def timed(self) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.last_ms = (time.perf_counter() - t0) * 1e3
            self._ms.append(self.last_ms)

    def values(self) -> list[float]:
        return list(self._ms)

    def clear(self) -> None:
        self._ms.clear()
