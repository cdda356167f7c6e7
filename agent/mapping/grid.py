"""A set of aligned 2-D layers over the map frame that grows when the robot or its sensing leaves it.

Cell ``[i, j]`` (row i, col j) has its centre at ``(x0 + (j + 0.5) res, y0 + (i + 0.5) res)`` (DESIGN.md), so
rows run along map +y and columns along map +x. Growth pads whole chunks so it happens rarely; the origin moves
by whole cells, so existing cells keep their world position exactly.
"""

from __future__ import annotations

import math

import numpy as np


class LayeredGrid:
    """Named numpy layers sharing one shape, resolution and origin."""

    def __init__(
        self, res_m: float, origin_xy_m: tuple[float, float], shape: tuple[int, int], chunk_cells: int
    ):
        if res_m <= 0.0:
            raise ValueError(f"res_m must be positive, got {res_m}")
        if shape[0] <= 0 or shape[1] <= 0:
            raise ValueError(f"shape must be positive, got {shape}")
        self.res_m = float(res_m)
        self.origin_xy_m = (float(origin_xy_m[0]), float(origin_xy_m[1]))
        self.shape = (int(shape[0]), int(shape[1]))
        self.chunk_cells = int(chunk_cells)
        self.layers: dict[str, np.ndarray] = {}
        self.grow_count = 0

    def add_layer(self, name: str, dtype: np.dtype | type, fill: float = 0) -> np.ndarray:
        if name not in self.layers:
            self.layers[name] = np.full(self.shape, fill, dtype=dtype)
        return self.layers[name]

    def world_to_cell(
        self, x_m: np.ndarray | float, y_m: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices (unclipped, may lie outside) of world points."""
        j = np.floor((np.asarray(x_m) - self.origin_xy_m[0]) / self.res_m).astype(np.int64)
        i = np.floor((np.asarray(y_m) - self.origin_xy_m[1]) / self.res_m).astype(np.int64)
        return i, j

    def cell_to_world(self, i: np.ndarray | float, j: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        x = self.origin_xy_m[0] + (np.asarray(j) + 0.5) * self.res_m
        y = self.origin_xy_m[1] + (np.asarray(i) + 0.5) * self.res_m
        return x, y

    def inside(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return (i >= 0) & (i < self.shape[0]) & (j >= 0) & (j < self.shape[1])

    def ensure_contains(self, xs_m: np.ndarray, ys_m: np.ndarray, margin_m: float) -> tuple[int, int]:
        """Grow so that every point plus ``margin_m`` lies inside. Returns the (rows, cols) shift of old cells."""
        if xs_m.size == 0:
            return 0, 0
        m = margin_m
        i_lo, j_lo = self.world_to_cell(float(np.min(xs_m)) - m, float(np.min(ys_m)) - m)
        i_hi, j_hi = self.world_to_cell(float(np.max(xs_m)) + m, float(np.max(ys_m)) + m)
        pad_top = self._chunks(-int(i_lo)) if i_lo < 0 else 0
        pad_left = self._chunks(-int(j_lo)) if j_lo < 0 else 0
        pad_bottom = self._chunks(int(i_hi) - self.shape[0] + 1) if i_hi >= self.shape[0] else 0
        pad_right = self._chunks(int(j_hi) - self.shape[1] + 1) if j_hi >= self.shape[1] else 0
        if not (pad_top or pad_left or pad_bottom or pad_right):
            return 0, 0
        pads = ((pad_top, pad_bottom), (pad_left, pad_right))
        for name, arr in self.layers.items():
            fill = arr.flat[0] * 0  # every layer's background is zero
            self.layers[name] = np.pad(arr, pads, mode="constant", constant_values=fill)
        self.shape = (self.shape[0] + pad_top + pad_bottom, self.shape[1] + pad_left + pad_right)
        self.origin_xy_m = (
            self.origin_xy_m[0] - pad_left * self.res_m,
            self.origin_xy_m[1] - pad_top * self.res_m,
        )
        self.grow_count += 1
        return pad_top, pad_left

    def _chunks(self, cells: int) -> int:
        return int(math.ceil(cells / self.chunk_cells)) * self.chunk_cells
