"""The map stream: full uint8 layer grids in, keyframe / tile-delta ``MapUpdate``s out, and back.

Why tiles: a growing exploration map changes only near the robot, so sending the 64×64 tiles that changed
costs a small fraction of re-sending the grid. Each tile is an 8-bit grayscale PNG (lossless).

- ``MapStreamEncoder.encode`` compares the new layers with the last ones sent and returns a delta of the
  changed tiles, a keyframe (every ``keyframe_interval_s``, 30 s by default; on ``request_keyframe()``; on
  the first call; whenever the geometry changes other than by growing), or ``None`` if nothing changed. When the map grows
  and the old grid sits at a whole-tile offset inside the new one (grow by multiples of ``tile_size`` cells
  at the top and left), the update is a delta: the receiver shifts its grid into the larger one and applies
  the tiles that differ from the shifted old grid. ``snapshot()`` gives a keyframe of the current grid without disturbing the stream, for late joiners.
- ``MapStreamDecoder.apply`` rebuilds the grids. It tracks ``seq``: after a gap, a publisher restart or a bad
  tile it keeps applying deltas (tiles carry whole contents) but reports ``needs_keyframe`` until a keyframe
  makes it exact again.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from transport.messages import MAX_GRID_CELLS, MapTile, MapUpdate

log = logging.getLogger(__name__)

LAYERS: tuple[str, ...] = ("cells", "room")
"""Layer names, in the order tiles are sent."""

DEFAULT_KEYFRAME_INTERVAL_S = 30.0
"""Default period of unrequested keyframes, seconds. They are only a safety net for receivers that never ask
(``MapFollower`` and the server request a snapshot as soon as they see a gap), and each one re-sends the
whole map: in ``bench/transport.py --sweep`` they were 17% of an exploring robot's map stream at 10 s and
are 6% at 30 s (docs/transport.md)."""


def encode_tile(tile: np.ndarray, compression: int = 6) -> bytes:
    """PNG-encode one uint8 (h, w) tile; zlib level 6 was about 18% smaller than 1 at the same speed here."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(tile), [cv2.IMWRITE_PNG_COMPRESSION, compression])
    if not ok:
        raise ValueError("OpenCV could not PNG-encode a map tile")
    return buf.tobytes()


def decode_tile(png: bytes, shape: tuple[int, int]) -> np.ndarray:
    """Decode a PNG tile, checking it is 8-bit single-channel of the given (h, w); ValueError otherwise."""
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED) if png else None
    if img is None or img.dtype != np.uint8 or img.ndim != 2 or img.shape != shape:
        got = None if img is None else (img.dtype, img.shape)
        raise ValueError(f"map tile should be an 8-bit grayscale PNG of shape {shape}, got {got}")
    return img


def _changed_tiles(prev: np.ndarray, cur: np.ndarray, ts: int) -> list[tuple[int, int]]:
    """(ti, tj) of every tile where prev and cur differ (both the same shape)."""
    h, w = cur.shape
    nti, ntj = -(-h // ts), -(-w // ts)
    diff = prev != cur
    if not diff.any():
        return []
    padded = np.zeros((nti * ts, ntj * ts), dtype=bool)
    padded[:h, :w] = diff
    hit = padded.reshape(nti, ts, ntj, ts).any(axis=(1, 3))
    return [(int(i), int(j)) for i, j in zip(*np.nonzero(hit), strict=True)]


def _nonzero_tiles(cur: np.ndarray, ts: int) -> list[tuple[int, int]]:
    return _changed_tiles(np.zeros_like(cur), cur, ts)


Geometry = tuple[float, float, float, int, int]
"""(res_m, origin_x_m, origin_y_m, width, height) of a grid."""


def grid_shift(old: Geometry, new: Geometry) -> tuple[int, int] | None:
    """(rows, cols) at which the old grid lies inside the new one, if the new one only grew; else None."""
    res, ox, oy, w, h = old
    nres, nox, noy, nw, nh = new
    if abs(res - nres) > 1e-12 * max(1.0, res):
        return None
    dj_f, di_f = (ox - nox) / res, (oy - noy) / res
    di, dj = round(di_f), round(dj_f)
    if abs(di - di_f) > 1e-6 or abs(dj - dj_f) > 1e-6 or di < 0 or dj < 0 or di + h > nh or dj + w > nw:
        return None
    return di, dj


def shifted(grid: np.ndarray, shift: tuple[int, int], shape: tuple[int, int]) -> np.ndarray:
    """The grid placed at (rows, cols) = shift inside a zero grid of the given shape."""
    out = np.zeros(shape, grid.dtype)
    di, dj = shift
    out[di : di + grid.shape[0], dj : dj + grid.shape[1]] = grid
    return out


def reshaped_tiles(
    old_hw: tuple[int, int], shift: tuple[int, int], new_hw: tuple[int, int], ts: int
) -> set[tuple[int, int]]:
    """(ti, tj), in the grown grid, of the old grid's clipped edge tiles that the growth made larger.

    A grid whose height or width is not a multiple of ``ts`` has short tiles along its bottom or right
    edge; when it grows past them (``shift`` must be whole tiles) they cover more cells, so a copy of the
    old tile no longer fits: the encoder re-sends them and ``MapTileCache`` forgets its old ones.
    """
    (h0, w0), (di, dj), (h, w) = old_hw, shift, new_hw
    ri, rj = di // ts, dj // ts
    nti0, ntj0 = -(-h0 // ts), -(-w0 // ts)
    out: set[tuple[int, int]] = set()
    if h0 % ts and min(ts, h - (h0 // ts) * ts - di) != h0 % ts:  # the short bottom row of tiles grew
        out.update((h0 // ts + ri, tj + rj) for tj in range(ntj0))
    if w0 % ts and min(ts, w - (w0 // ts) * ts - dj) != w0 % ts:  # the short right column of tiles grew
        out.update((ti + ri, w0 // ts + rj) for ti in range(nti0))
    return out


def _tile(grid: np.ndarray, ti: int, tj: int, ts: int) -> np.ndarray:
    return grid[ti * ts : (ti + 1) * ts, tj * ts : (tj + 1) * ts]


class MapStreamEncoder:
    """Turns successive full grids into keyframes and tile deltas (one encoder per published map)."""

    def __init__(
        self,
        *,
        tile_size: int = 64,
        keyframe_interval_s: float = DEFAULT_KEYFRAME_INTERVAL_S,
        png_compression: int = 6,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not 8 <= tile_size <= 1024:
            raise ValueError(f"tile_size should be 8..1024 cells, got {tile_size}")
        self.tile_size = tile_size
        self.keyframe_interval_s = keyframe_interval_s
        self.png_compression = png_compression
        self._clock = clock
        self._seq = 0
        self._last: dict[str, np.ndarray] = {}
        self._geom: tuple[float, float, float, int, int] | None = None
        self._labels: list[str] = []
        self._version = 0
        self._mission_id: str | None = None
        self._last_key_t = -float("inf")
        self._want_key = True

    @property
    def seq(self) -> int:
        """Sequence number of the last update returned (0 before the first)."""
        return self._seq

    def request_keyframe(self) -> None:
        """Make the next ``encode`` return a keyframe (e.g. when a receiver reports a gap)."""
        self._want_key = True

    def encode(
        self,
        cells: np.ndarray,
        room: np.ndarray | None = None,
        *,
        res_m: float,
        origin_xy_m: tuple[float, float],
        room_labels: list[str] | None = None,
        map_version: int | None = None,
        mission_id: str | None = None,
        stamp_ns: int | None = None,
        force_keyframe: bool = False,
    ) -> MapUpdate | None:
        """The update that brings a receiver from the last grid sent to this one; None if nothing changed.

        ``cells`` and ``room`` are uint8 (H, W) grids in ROS order (row i along +y, column j along +x);
        ``room`` defaults to all zeros. ``origin_xy_m`` is the map-frame corner of cell [0, 0].
        """
        layers = {"cells": self._check_layer("cells", cells, None)}
        layers["room"] = (
            np.zeros_like(layers["cells"]) if room is None else self._check_layer("room", room, cells.shape)
        )
        h, w = layers["cells"].shape
        geom = (float(res_m), float(origin_xy_m[0]), float(origin_xy_m[1]), w, h)
        labels = list(room_labels or [])
        now = self._clock()
        prev = self._last
        grown: set[tuple[int, int]] = set()
        key = force_keyframe or self._want_key or now - self._last_key_t >= self.keyframe_interval_s
        if not key and geom != self._geom:
            # The map grew: if the old grid sits at a whole-tile offset inside the new one, send a delta
            # against the shifted old grid instead of a keyframe.
            shift = grid_shift(self._geom, geom) if self._geom is not None else None
            if shift is None or shift[0] % self.tile_size or shift[1] % self.tile_size:
                key = True
            else:
                prev = {name: shifted(g, shift, (h, w)) for name, g in self._last.items()}
                grown = reshaped_tiles(self._last["cells"].shape, shift, (h, w), self.tile_size)
        if key:
            changed = {name: _nonzero_tiles(g, self.tile_size) for name, g in layers.items()}
        else:
            changed = {name: _changed_tiles(prev[name], g, self.tile_size) for name, g in layers.items()}
            if grown:  # old short edge tiles that now cover more cells: re-send those with content
                ts = self.tile_size
                for name, g in layers.items():
                    extra = {t for t in grown if _tile(g, *t, ts).any()} - set(changed[name])
                    changed[name] = sorted({*changed[name], *extra})
            nothing = not any(changed.values()) and geom == self._geom
            if nothing and labels == self._labels and mission_id == self._mission_id:
                return None
        self._version = int(map_version) if map_version is not None else self._version + 1
        self._last = {name: g.copy() for name, g in layers.items()}
        self._geom, self._labels, self._mission_id = geom, labels, mission_id
        if key:
            self._last_key_t, self._want_key = now, False
        self._seq += 1
        return self._update("keyframe" if key else "delta", changed, stamp_ns)

    def snapshot(self, stamp_ns: int | None = None) -> MapUpdate | None:
        """A keyframe of the last grid sent, with the current ``seq`` so later deltas continue it."""
        if self._geom is None:
            return None
        changed = {name: _nonzero_tiles(g, self.tile_size) for name, g in self._last.items()}
        return self._update("keyframe", changed, stamp_ns)

    def _check_layer(self, name: str, grid: np.ndarray, shape: tuple[int, ...] | None) -> np.ndarray:
        if not isinstance(grid, np.ndarray) or grid.ndim != 2 or grid.dtype != np.uint8:
            got = (getattr(grid, "dtype", None), getattr(grid, "shape", None))
            raise ValueError(f"layer {name!r} should be a uint8 array of shape (H, W), got {got}")
        if shape is not None and grid.shape != shape:
            raise ValueError(f"layer {name!r} has shape {grid.shape}, expected {shape} like 'cells'")
        if not (1 <= grid.shape[0] <= MAX_GRID_CELLS and 1 <= grid.shape[1] <= MAX_GRID_CELLS):
            raise ValueError(f"layer {name!r} of shape {grid.shape} exceeds {MAX_GRID_CELLS} cells a side")
        return grid

    def _update(
        self, kind: str, changed: dict[str, list[tuple[int, int]]], stamp_ns: int | None
    ) -> MapUpdate:
        assert self._geom is not None
        res_m, ox, oy, w, h = self._geom
        ts = self.tile_size
        tiles = [
            MapTile(
                layer=name,  # type: ignore[arg-type]
                ti=ti,
                tj=tj,
                png=encode_tile(_tile(self._last[name], ti, tj, ts), self.png_compression),
            )
            for name in LAYERS
            for ti, tj in changed[name]
        ]
        extra = {} if stamp_ns is None else {"stamp_ns": stamp_ns}
        return MapUpdate(
            seq=self._seq,
            kind=kind,  # type: ignore[arg-type]
            map_version=self._version,
            res_m=res_m,
            origin_x_m=ox,
            origin_y_m=oy,
            width=w,
            height=h,
            tile_size=ts,
            tiles=tiles,
            room_labels=self._labels,
            mission_id=self._mission_id,
            **extra,
        )


@dataclass(frozen=True)
class MapApplyResult:
    """What ``MapStreamDecoder.apply`` did with one update."""

    applied: bool
    """The grids changed (or were reset) from this update."""
    needs_keyframe: bool
    """The grids may differ from the publisher's until a keyframe arrives: ask for one."""
    reason: str = ""
    """Why not applied, or why a keyframe is needed ("gap 3 -> 7", "delta before any keyframe", ...)."""


class MapStreamDecoder:
    """Rebuilds the exact layer grids from a stream of ``MapUpdate``s."""

    def __init__(self) -> None:
        self.cells: np.ndarray | None = None
        """The ``cells`` layer, uint8 (height, width), or None before the first keyframe."""
        self.room: np.ndarray | None = None
        """The ``room`` layer, uint8 (height, width), or None before the first keyframe."""
        self.res_m = 0.0
        self.origin_xy_m = (0.0, 0.0)
        self.room_labels: list[str] = []
        self.map_version = -1
        self.mission_id: str | None = None
        self.last_seq = 0
        self.needs_keyframe = True
        """True until a keyframe arrives, and again after any gap or bad tile."""
        self.gaps = 0
        """Number of sequence gaps seen."""

    @property
    def ready(self) -> bool:
        """A grid exists (it may be stale while ``needs_keyframe``)."""
        return self.cells is not None

    def apply(self, upd: MapUpdate) -> MapApplyResult:
        """Apply one update; never raises for a bad update (it reports it)."""
        if upd.kind == "keyframe":
            return self._apply_keyframe(upd)
        if self.cells is None:
            self.needs_keyframe = True
            return MapApplyResult(False, True, "delta before any keyframe")
        mine: Geometry = (self.res_m, *self.origin_xy_m, self.cells.shape[1], self.cells.shape[0])
        geom: Geometry = (upd.res_m, upd.origin_x_m, upd.origin_y_m, upd.width, upd.height)
        if geom != mine or upd.tile_size != self._ts:
            shift = grid_shift(mine, geom) if upd.tile_size == self._ts else None
            if shift is None:
                self.needs_keyframe = True
                return MapApplyResult(False, True, "delta for a different map geometry")
            # A grown map: move what we have to its place in the larger grid, then apply the tiles.
            self.cells = shifted(self.cells, shift, (upd.height, upd.width))
            self.room = shifted(self.room, shift, (upd.height, upd.width)) if self.room is not None else None
            self.origin_xy_m = (upd.origin_x_m, upd.origin_y_m)
        reason = ""
        if upd.seq != self.last_seq + 1:
            self.gaps += 1
            self.needs_keyframe = True
            reason = f"gap {self.last_seq} -> {upd.seq}"
        if upd.seq > self.last_seq:
            self.last_seq = upd.seq
        bad = self._apply_tiles(upd)
        if bad:
            self.needs_keyframe = True
            reason = reason or bad
        self._meta(upd)
        return MapApplyResult(True, self.needs_keyframe, reason)

    def _apply_keyframe(self, upd: MapUpdate) -> MapApplyResult:
        cells = np.zeros((upd.height, upd.width), np.uint8)
        room = np.zeros_like(cells)
        old = (self.cells, self.room, self._ts if self.cells is not None else 0)
        self.cells, self.room, self._ts = cells, room, upd.tile_size
        bad = self._apply_tiles(upd)
        if bad:
            # Keep whatever we had: a broken keyframe must not wipe a good map.
            self.cells, self.room, self._ts = old
            self.needs_keyframe = True
            return MapApplyResult(False, True, bad)
        self.res_m, self.origin_xy_m = upd.res_m, (upd.origin_x_m, upd.origin_y_m)
        self.last_seq = upd.seq
        self.needs_keyframe = False
        self._meta(upd)
        return MapApplyResult(True, False, "")

    def _meta(self, upd: MapUpdate) -> None:
        self.room_labels = list(upd.room_labels)
        self.map_version = upd.map_version
        self.mission_id = upd.mission_id

    def _apply_tiles(self, upd: MapUpdate) -> str:
        """Decode every tile first, then write them all: a bad tile leaves the grids untouched."""
        assert self.cells is not None and self.room is not None
        ts, (h, w) = upd.tile_size, self.cells.shape
        decoded = []
        for t in upd.tiles:
            i0, j0 = t.ti * ts, t.tj * ts
            if i0 >= h or j0 >= w:
                return f"tile ({t.ti}, {t.tj}) outside a {h}x{w} grid"
            shape = (min(ts, h - i0), min(ts, w - j0))
            try:
                decoded.append((t.layer, i0, j0, decode_tile(t.png, shape)))
            except ValueError as e:
                return str(e)
        for layer, i0, j0, img in decoded:
            grid = self.cells if layer == "cells" else self.room
            grid[i0 : i0 + img.shape[0], j0 : j0 + img.shape[1]] = img
        return ""

    _ts: int = 64


class MapTileCache:
    """The current map as its compressed tiles, kept from the updates themselves (no PNG work).

    The bus keeps one per robot it publishes maps for, so it can answer a late joiner's snapshot with a
    keyframe of exactly what was streamed; its ``seq`` lets the receiver continue with the next delta.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: MapUpdate | None = None
        self._tiles: dict[tuple[str, int, int], bytes] = {}
        self._stale = False

    def apply(self, upd: MapUpdate) -> None:
        """Record an update as sent (in order)."""
        with self._lock:
            if upd.kind == "keyframe" or self._last is None:
                self._tiles, self._stale = {}, upd.kind != "keyframe"
            elif self._geometry(upd) != self._geometry(self._last):
                old, new = self._geometry(self._last), self._geometry(upd)
                shift = grid_shift(old[:5], new[:5]) if old[5] == new[5] else None
                ts = new[5]
                if shift is None or shift[0] % ts or shift[1] % ts:
                    # Not a whole-tile growth (no encoder of ours sends that): wait for a keyframe.
                    self._tiles, self._stale = {}, True
                else:
                    di, dj = shift[0] // ts, shift[1] // ts
                    # Short edge tiles that the growth enlarged no longer fit: the encoder re-sends those
                    # with content in this update (applied below); the others are now all zero.
                    grown = reshaped_tiles((old[4], old[3]), shift, (new[4], new[3]), ts)
                    self._tiles = {
                        (lay, ti + di, tj + dj): png
                        for (lay, ti, tj), png in self._tiles.items()
                        if (ti + di, tj + dj) not in grown
                    }
            for t in upd.tiles:
                self._tiles[(t.layer, t.ti, t.tj)] = t.png
            self._last = upd

    def keyframe(self) -> MapUpdate | None:
        """A keyframe of the current map (None before any update)."""
        with self._lock:
            if self._last is None or self._stale:
                return None
            tiles = [
                MapTile(layer=layer, ti=ti, tj=tj, png=png) for (layer, ti, tj), png in self._tiles.items()
            ]
            return self._last.model_copy(update={"kind": "keyframe", "tiles": tiles})

    @staticmethod
    def _geometry(u: MapUpdate) -> tuple[float, float, float, int, int, int]:
        return (u.res_m, u.origin_x_m, u.origin_y_m, u.width, u.height, u.tile_size)
