"""Small objects: shapes, attributes, and where they go (receptacle surfaces, floor, walls, under furniture).

The receptacle for each instance is drawn from the private placement priors (receptacle x room weights) in the
default world, or uniformly over all rooms' receptacles in the ``shuffled`` control world. A fraction of the
objects is misplaced onto any receptacle, and some are hidden under beds, sofas and tables, near an open edge.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agent.sim.catalog import MATERIAL_TEXTURE, PALETTE, SIZE_SCALE, SMALL_OBJECTS
from agent.sim.furniture import RoomPacker, footprint_of
from agent.sim.world import Instance, Part, Room, Surface

WALL_HUNG_Z_M = {
    "Painting": 1.3,
    "Picture": 1.35,
    "Clock": 1.6,
    "Towel": 0.85,
    "Television": 1.1,
    "ElectricGuitar": 0.6,
}
HIDDEN_SHADE = 0.55
"""Colour factor of objects under furniture: a cheap stand-in for the shadow there."""


@dataclass(slots=True)
class Slot:
    """Where an object may go: a furniture receptacle, or a room's floor / wall (receptacle None)."""

    kind: str
    """``furniture``, ``Floor`` or ``Wall``."""
    room_id: int
    receptacle: Instance | None = None


@dataclass(slots=True)
class Placed:
    """Bookkeeping of occupied footprints per surface, keyed by (receptacle id, surface index)."""

    rects: dict[tuple[int, int], list[tuple[float, float, float, float]]] = field(default_factory=dict)

    def free(self, key, rect) -> bool:
        for r in self.rects.get(key, []):
            if (
                rect[0] < r[2] + 0.02
                and r[0] < rect[2] + 0.02
                and rect[1] < r[3] + 0.02
                and r[1] < rect[3] + 0.02
            ):
                return False
        return True

    def add(self, key, rect) -> None:
        self.rects.setdefault(key, []).append(rect)


def object_parts(cat: str, rect, z0: float, h: float, rgb, material: str, shade: float = 1.0) -> list[Part]:
    """World boxes of a small object occupying ``rect`` (x0, y0, x1, y1) from height ``z0`` to ``z0 + h``."""
    tex, noise = MATERIAL_TEXTURE.get(material, (1, 0.04))
    x0, y0, x1, y1 = rect
    col = tuple(int(c * shade) for c in rgb)

    def sh(c: tuple[int, int, int]) -> tuple[int, int, int]:
        return tuple(int(v * shade) for v in c)

    shape = SMALL_OBJECTS[cat].shape
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    hw, hd = (x1 - x0) / 2, (y1 - y0) / 2
    if shape == "plant":
        zp = z0 + 0.35 * h
        return [
            Part(
                (cx - hw * 0.6, cy - hd * 0.6, z0),
                (cx + hw * 0.6, cy + hd * 0.6, zp),
                sh((150, 80, 50)),
                1,
                0.05,
            ),
            Part((x0, y0, zp), (x1, y1, z0 + h), col, 3, 0.25),
        ]
    if shape == "tv":
        return [
            Part(
                (cx - hw * 0.3, cy - hd * 0.3, z0), (cx + hw * 0.3, cy + hd * 0.3, z0 + 0.06), col, tex, noise
            ),
            Part((x0, y0, z0 + 0.06), (x1, y1, z0 + h), sh((25, 25, 30)), 1, 0.02),
        ]
    if shape == "laptop":
        thin_x = (x1 - x0) < (y1 - y0)
        base = Part((x0, y0, z0), (x1, y1, z0 + 0.02), col, tex, noise)
        if thin_x:
            screen = Part((x0, y0, z0 + 0.02), (x0 + 0.015, y1, z0 + h), col, tex, noise)
        else:
            screen = Part((x0, y0, z0 + 0.02), (x1, y0 + 0.015, z0 + h), col, tex, noise)
        return [base, screen]
    if shape == "lamp":
        return [
            Part(
                (cx - hw * 0.5, cy - hd * 0.5, z0),
                (cx + hw * 0.5, cy + hd * 0.5, z0 + 0.03),
                sh((60, 60, 60)),
                1,
                0.02,
            ),
            Part(
                (cx - 0.01, cy - 0.01, z0 + 0.03),
                (cx + 0.01, cy + 0.01, z0 + 0.7 * h),
                sh((80, 80, 80)),
                1,
                0.02,
            ),
            Part((x0, y0, z0 + 0.7 * h), (x1, y1, z0 + h), col, tex, noise),
        ]
    if shape == "house":
        return [
            Part((x0, y0, z0), (x1, y1, z0 + 0.6 * h), col, 3, 0.2),
            Part(
                (cx - hw * 0.6, y0, z0 + 0.6 * h), (cx + hw * 0.6, y1, z0 + h), sh((240, 240, 240)), 1, 0.05
            ),
        ]
    return [Part((x0, y0, z0), (x1, y1, z0 + h), col, tex, noise)]


def sample_attributes(rng: np.random.Generator, cat: str, exclude_color: str | None = None) -> dict[str, str]:
    kind = SMALL_OBJECTS[cat]
    colors = [c for c in kind.colors if c != exclude_color] or list(kind.colors)
    return {
        "color": str(rng.choice(colors)),
        "size": str(rng.choice(["small", "medium", "large"], p=[0.3, 0.45, 0.25])),
        "material": str(rng.choice(list(kind.materials))),
    }


def object_dims(cat: str, attrs: dict[str, str]) -> tuple[float, float, float]:
    w, d, h = SMALL_OBJECTS[cat].size_m
    s = SIZE_SCALE[attrs["size"]]
    return w * s, d * s, h * s


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """rng.uniform that tolerates an empty (or rounding-inverted) range by returning ``lo``."""
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


class ObjectPlacer:
    """Places small-object instances into a furnished scene."""

    def __init__(
        self,
        rng: np.random.Generator,
        rooms: list[Room],
        furniture: list[Instance],
        packers: dict[int, RoomPacker],
    ) -> None:
        self.rng = rng
        self.rooms = rooms
        self.furniture = furniture
        self.packers = packers
        self.placed = Placed()

    def slots(self) -> list[Slot]:
        out = [
            Slot("furniture", f.room_id, f) for f in self.furniture if any(not s.under for s in f.surfaces)
        ]
        out += [Slot("Floor", r.id) for r in self.rooms] + [Slot("Wall", r.id) for r in self.rooms]
        return out

    def place(self, iid: int, cat: str, attrs: dict[str, str], slot: Slot, hidden: bool) -> Instance | None:
        """Try to put one object into ``slot`` (under its furniture when ``hidden``); None if it does not fit."""
        w, d, h = object_dims(cat, attrs)
        if self.rng.random() < 0.5:
            w, d = d, w
        rgb = PALETTE[attrs["color"]]
        if slot.kind == "Floor":
            return self._on_floor(iid, cat, attrs, slot.room_id, w, d, h, rgb)
        if slot.kind == "Wall":
            return self._on_wall(iid, cat, attrs, slot.room_id, rgb)
        rec = slot.receptacle
        assert rec is not None
        cands = [
            (k, s) for k, s in enumerate(rec.surfaces) if s.under == hidden and s.clearance_m >= h + 0.04
        ]
        if not cands:
            return None
        for _ in range(12):
            k, s = cands[int(self.rng.integers(len(cands)))]
            if hidden:
                rect = self._under_rect(rec, s, w, d)
                if rect is None:
                    continue
            else:
                if s.x1 - s.x0 < w or s.y1 - s.y0 < d:
                    continue
                x = _uniform(self.rng, s.x0, s.x1 - w)
                y = _uniform(self.rng, s.y0, s.y1 - d)
                rect = (x, y, x + w, y + d)
            if not self.placed.free((rec.id, k), rect):
                continue
            self.placed.add((rec.id, k), rect)
            parts = object_parts(cat, rect, s.z_m, h, rgb, attrs["material"], HIDDEN_SHADE if hidden else 1.0)
            return Instance(
                iid,
                cat,
                "object",
                rec.room_id,
                parts,
                attrs,
                receptacle_id=rec.id,
                support="under" if hidden else "on",
                hidden=hidden,
            )
        return None

    def _under_rect(
        self, rec: Instance, s: Surface, w: float, d: float
    ) -> tuple[float, float, float, float] | None:
        """A footprint just inside an open edge of the free floor under ``rec`` (0-0.06 m behind the plinth)."""
        pk = self.packers[rec.room_id]
        sides = []
        if s.x0 - pk.x0 > 0.3:
            sides.append("w")
        if pk.x1 - s.x1 > 0.3:
            sides.append("e")
        if s.y0 - pk.y0 > 0.3:
            sides.append("s")
        if pk.y1 - s.y1 > 0.3:
            sides.append("n")
        if not sides:
            return None
        side = sides[int(self.rng.integers(len(sides)))]
        inset = _uniform(self.rng, 0.0, 0.06)
        if side in ("w", "e"):
            if s.y1 - s.y0 < d + 0.1 or s.x1 - s.x0 < w + inset + 0.05:
                return None
            y = _uniform(self.rng, s.y0 + 0.05, s.y1 - d - 0.05)
            x = s.x0 + inset if side == "w" else s.x1 - inset - w
            return (x, y, x + w, y + d)
        if s.x1 - s.x0 < w + 0.1 or s.y1 - s.y0 < d + inset + 0.05:
            return None
        x = _uniform(self.rng, s.x0 + 0.05, s.x1 - w - 0.05)
        y = s.y0 + inset if side == "s" else s.y1 - inset - d
        return (x, y, x + w, y + d)

    def _on_floor(self, iid, cat, attrs, room_id, w, d, h, rgb) -> Instance | None:
        pk = self.packers[room_id]
        for _ in range(15):
            slot = pk.wall_slot(self.rng, w, d)
            if slot is None:
                continue
            (ox, oy), facing = slot
            rect = footprint_of((ox, oy), facing, w, d)
            if not pk.fits(rect) or not pk.walkable_if(rect):
                continue
            pk.place(rect)
            parts = object_parts(cat, rect, 0.0, h, rgb, attrs["material"])
            return Instance(iid, cat, "object", room_id, parts, attrs, support="on")
        return None

    def _on_wall(self, iid, cat, attrs, room_id, rgb) -> Instance | None:
        pk = self.packers[room_id]
        w, t, h = object_dims(cat, attrs)
        t = max(min(t, 0.08), 0.02)
        z0 = WALL_HUNG_Z_M.get(cat, 1.2)
        tall = [
            f.footprint() for f in self.furniture if f.room_id == room_id and f.bounds()[1][2] > z0 - 0.05
        ]
        for _ in range(15):
            side = int(self.rng.integers(4))
            if side < 2:
                if pk.y1 - pk.y0 < w + 0.2:
                    continue
                y = _uniform(self.rng, pk.y0 + 0.1, pk.y1 - w - 0.1)
                x = pk.x0 if side == 0 else pk.x1 - t
                rect = (x, y, x + t, y + w)
            else:
                if pk.x1 - pk.x0 < w + 0.2:
                    continue
                x = _uniform(self.rng, pk.x0 + 0.1, pk.x1 - w - 0.1)
                y = pk.y0 if side == 2 else pk.y1 - t
                rect = (x, y, x + w, y + t)
            if pk.keepout[self._cells(pk, rect)].any():
                continue
            if any(
                rect[0] < f[2] + 0.05
                and f[0] < rect[2] + 0.05
                and rect[1] < f[3] + 0.05
                and f[1] < rect[3] + 0.05
                for f in tall
            ):
                continue
            if not self.placed.free((-1 - room_id, 0), rect):
                continue
            self.placed.add((-1 - room_id, 0), rect)
            parts = object_parts(cat, rect, z0, h, rgb, attrs["material"])
            return Instance(iid, cat, "object", room_id, parts, attrs, support="on")
        return None

    @staticmethod
    def _cells(pk: RoomPacker, rect) -> tuple[slice, slice]:
        j0 = int(np.clip(np.floor((rect[0] - pk.x0) / pk.RES), 0, pk.nx))
        j1 = int(np.clip(np.ceil((rect[2] - pk.x0) / pk.RES), 0, pk.nx))
        i0 = int(np.clip(np.floor((rect[1] - pk.y0) / pk.RES), 0, pk.ny))
        i1 = int(np.clip(np.ceil((rect[3] - pk.y0) / pk.RES), 0, pk.ny))
        return slice(i0, max(i1, i0 + 1)), slice(j0, max(j1, j0 + 1))
