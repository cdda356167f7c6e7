"""Furniture (receptacles): part layouts, support surfaces and placement inside a room.

Furniture is built in a local frame (u across the width, v from the back at 0 to the front at ``d``, z up) and
turned into world boxes by its facing direction. Wall pieces stand with their back to a wall; tables go free in
the room. A placement is accepted only if the room's free space stays connected and reaches every door, so each
room stays walkable for a robot of radius about 0.2 m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from agent.sim.catalog import MATERIAL_TEXTURE, PALETTE
from agent.sim.world import Door, Instance, Part, Room, Surface

# category -> (width range, depth range, height, placement "wall" | "center")
FURNITURE_DIMS: dict[str, tuple[tuple[float, float], tuple[float, float], float, str]] = {
    "Counter": ((1.2, 2.4), (0.6, 0.6), 0.9, "wall"),
    "Fridge": ((0.75, 0.8), (0.7, 0.7), 1.8, "wall"),
    "Stove": ((0.6, 0.75), (0.6, 0.6), 0.9, "wall"),
    "Sink": ((0.6, 0.8), (0.5, 0.5), 0.85, "wall"),
    "DiningTable": ((1.2, 1.7), (0.8, 1.0), 0.75, "center"),
    "Sofa": ((1.6, 2.2), (0.85, 0.9), 0.85, "wall"),
    "TVStand": ((1.0, 1.5), (0.4, 0.45), 0.5, "wall"),
    "CoffeeTable": ((0.9, 1.2), (0.5, 0.6), 0.42, "center"),
    "Bed": ((1.4, 1.8), (2.0, 2.05), 0.6, "wall"),
    "Dresser": ((0.8, 1.2), (0.5, 0.5), 0.9, "wall"),
    "Desk": ((1.0, 1.4), (0.6, 0.65), 0.76, "wall"),
    "SideTable": ((0.45, 0.5), (0.45, 0.5), 0.6, "wall"),
    "Shelving": ((0.8, 1.2), (0.35, 0.4), 1.8, "wall"),
    "Toilet": ((0.45, 0.5), (0.7, 0.7), 0.8, "wall"),
    "Bathtub": ((1.5, 1.7), (0.75, 0.8), 0.55, "wall"),
}

ROBOT_CLEAR_M = 0.22
"""Half-width of the corridor kept free around furniture when checking that a room stays walkable."""


@dataclass(slots=True)
class Local:
    """A box in the furniture's local frame: (u0, v0, z0, u1, v1, z1), with an optional fixed colour."""

    box: tuple[float, float, float, float, float, float]
    color: tuple[int, int, int] | None = None


def _legs(w: float, d: float, z1: float, t: float = 0.05) -> list[Local]:
    return [Local((u, v, 0.0, u + t, v + t, z1)) for u in (0.0, w - t) for v in (0.0, d - t)]


BED_PLINTH_M = 0.18
"""Height of the low board (kick plinth) around a bed's base, between its legs; the frame starts at 0.35 m."""
SOFA_PLINTH_M = 0.14
"""Height of the plinth around a sofa's base; the seat frame starts at 0.26 m."""
HIDDEN_TOP_MARGIN_M = 0.02
"""The under-surface clearance is plinth - this margin, and placement needs clearance >= height + 0.04, so a
hidden object's top stays at least 6 cm below the plinth's top edge."""


def _plinth(w: float, d: float, h: float, t: float = 0.03) -> list[Local]:
    """Four boards of thickness ``t`` along the outer edges, floor to ``h``.

    Why: with open sides, the floor under a bed shows from across the room (a ray from a 0.9 m camera passes
    under a 0.3 m frame from any distance). A plinth blocks the shallow rays of far viewpoints; the steep rays of
    a camera close by and looking down still clear it, so a hidden object is visible only from near.
    """
    return [
        Local((0, 0, 0, w, t, h)),
        Local((0, d - t, 0, w, d, h)),
        Local((0, t, 0, t, d - t, h)),
        Local((w - t, t, 0, w, d - t, h)),
    ]


def layout(cat: str, w: float, d: float, h: float) -> tuple[list[Local], list[tuple[float, ...]]]:
    """Local boxes and local surfaces ``(u0, v0, u1, v1, z, under, clearance)`` of a furniture piece."""
    dark, light, white = (40, 40, 45), (200, 200, 205), (240, 240, 240)
    if cat in ("Counter", "Dresser", "TVStand"):
        return [Local((0, 0, 0, w, d, h))], [(0, 0, w, d, h, 0, 1.0)]
    if cat == "Fridge":
        return [Local((0, 0, 0, w, d, h), light), Local((w * 0.9, d, 0.9, w * 0.95, d + 0.03, 1.5), dark)], [
            (0, 0, w, d, h, 0, 0.6)
        ]
    if cat == "Stove":
        return [Local((0, 0, 0, w, d, h - 0.02), light), Local((0, 0, h - 0.02, w, d, h), dark)], [
            (0, 0, w, d, h, 0, 1.0)
        ]
    if cat == "Sink":
        return [
            Local((0, 0, 0, w, d, h - 0.02), white),
            Local((0.1, 0.1, h - 0.02, w - 0.1, d - 0.08, h - 0.01), light),
        ], [(0, 0, w, 0.12, h, 0, 0.8)]
    if cat in ("DiningTable", "Desk", "CoffeeTable", "SideTable"):
        top = 0.05 if cat != "SideTable" else 0.04
        parts = [Local((0, 0, h - top, w, d, h))] + _legs(w, d, h - top)
        # no hidden placements under tables: their open sides show the floor beneath from anywhere
        return parts, [(0, 0, w, d, h, 0, 1.0)]
    if cat == "Sofa":
        leg = 0.26
        parts = (
            _legs(w, d, leg, 0.06)
            + _plinth(w, d, SOFA_PLINTH_M)
            + [
                Local((0, 0, leg, w, d, 0.45)),
                Local((0, 0, 0.45, w, 0.22, h)),
                Local((0, 0.22, 0.45, 0.16, d, 0.62)),
                Local((w - 0.16, 0.22, 0.45, w, d, 0.62)),
            ]
        )
        return parts, [
            (0.16, 0.22, w - 0.16, d, 0.45, 0, 0.4),
            (0.03, 0.03, w - 0.03, d - 0.03, 0.0, 1, SOFA_PLINTH_M - HIDDEN_TOP_MARGIN_M),
        ]
    if cat == "Bed":
        leg = 0.35
        parts = (
            _legs(w, d, leg, 0.06)
            + _plinth(w, d, BED_PLINTH_M)
            + [
                Local((0, 0, leg, w, d, 0.45)),
                Local((0.03, 0.03, 0.45, w - 0.03, d - 0.03, h), white),
                Local((0, 0, h, w, 0.06, 1.1)),
            ]
        )
        return parts, [
            (0.05, 0.06, w - 0.05, d - 0.05, h, 0, 0.8),
            (0.03, 0.03, w - 0.03, d - 0.03, 0.0, 1, BED_PLINTH_M - HIDDEN_TOP_MARGIN_M),
        ]
    if cat == "Shelving":
        t = 0.03
        boards = (0.0, 0.58, 1.16, 1.77)
        parts = [Local((0, 0, 0, t, d, h)), Local((w - t, 0, 0, w, d, h)), Local((t, 0, 0, w - t, 0.02, h))]
        surf = []
        for k, z in enumerate(boards):
            parts.append(Local((t, 0.02, z, w - t, d, z + t)))
            clearance = (boards[k + 1] - z - t) if k + 1 < len(boards) else 0.6
            surf.append((t, 0.02, w - t, d, z + t, 0, clearance))
        return parts, surf
    if cat == "Toilet":
        return [
            Local((0.05, 0.2, 0, w - 0.05, d, 0.4), white),
            Local((0, 0, 0, w, 0.2, h), white),
        ], [(0, 0, w, 0.2, h, 0, 0.6)]
    if cat == "Bathtub":
        t = 0.08
        return [
            Local((0, 0, 0, w, d, 0.1), white),
            Local((0, 0, 0, w, t, h), white),
            Local((0, d - t, 0, w, d, h), white),
            Local((0, 0, 0, t, d, h), white),
            Local((w - t, 0, 0, w, d, h), white),
        ], [(0, 0, w, t, h, 0, 1.0)]
    raise KeyError(f"unknown furniture category {cat!r}")


# facing direction -> (u axis, v axis) unit vectors in world xy
_FRAMES = {
    "+x": ((0.0, -1.0), (1.0, 0.0)),
    "-x": ((0.0, 1.0), (-1.0, 0.0)),
    "+y": ((1.0, 0.0), (0.0, 1.0)),
    "-y": ((-1.0, 0.0), (0.0, -1.0)),
}


def to_world(origin: tuple[float, float], facing: str, u: float, v: float) -> tuple[float, float]:
    (ux, uy), (vx, vy) = _FRAMES[facing]
    return origin[0] + u * ux + v * vx, origin[1] + u * uy + v * vy


def _rect(origin, facing, u0, v0, u1, v1) -> tuple[float, float, float, float]:
    xa, ya = to_world(origin, facing, u0, v0)
    xb, yb = to_world(origin, facing, u1, v1)
    return min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb)


def build_furniture(
    iid: int, cat: str, room_id: int, origin, facing, w, d, h, color_name, material
) -> Instance:
    """An :class:`Instance` for a furniture piece whose local (0, 0) corner sits at ``origin``."""
    tex, noise = MATERIAL_TEXTURE.get(material, (1, 0.04))
    base = PALETTE[color_name]
    locs, surfs = layout(cat, w, d, h)
    parts = []
    for loc in locs:
        u0, v0, z0, u1, v1, z1 = loc.box
        x0, y0, x1, y1 = _rect(origin, facing, u0, v0, u1, v1)
        col = loc.color if loc.color is not None else base
        parts.append(Part((x0, y0, z0), (x1, y1, z1), col, tex if loc.color is None else 1, noise))
    surfaces = []
    for u0, v0, u1, v1, z, under, clearance in surfs:
        x0, y0, x1, y1 = _rect(origin, facing, u0, v0, u1, v1)
        surfaces.append(Surface(x0, y0, x1, y1, float(z), bool(under), float(clearance)))
    attrs = {"color": color_name, "material": material, "size": "large" if w > 1.3 else "medium"}
    return Instance(iid, cat, "furniture", room_id, parts, attrs, surfaces=surfaces)


class RoomPacker:
    """Free-space bookkeeping for one room on a 0.05 m grid."""

    RES = 0.05

    def __init__(self, room: Room, doors: list[Door], wall_t: float) -> None:
        self.room = room
        self.wall_t = wall_t
        self.x0, self.y0 = room.x0 + wall_t, room.y0 + wall_t
        self.x1, self.y1 = room.x1 - wall_t, room.y1 - wall_t
        self.nx = int(round((self.x1 - self.x0) / self.RES))
        self.ny = int(round((self.y1 - self.y0) / self.RES))
        self.blocked = np.zeros((self.ny, self.nx), bool)  # [i=y, j=x]
        self.keepout = np.zeros_like(self.blocked)
        self.door_cells: list[tuple[int, int]] = []
        for d in doors:
            if room.id not in (d.room_a, d.room_b):
                continue
            # clearance zone: 0.9 m deep into the room in front of the door
            cx, cy = (d.x0 + d.x1) / 2, (d.y0 + d.y1) / 2
            if d.x1 - d.x0 < 0.2:
                zone = (cx - 0.9, d.y0 - 0.15, cx + 0.9, d.y1 + 0.15)
                inside = (min(max(cx, self.x0 + 0.3), self.x1 - 0.3), cy)
            else:
                zone = (d.x0 - 0.15, cy - 0.9, d.x1 + 0.15, cy + 0.9)
                inside = (cx, min(max(cy, self.y0 + 0.3), self.y1 - 0.3))
            self.keepout |= self._mask(zone)
            self.door_cells.append(self._cell(*inside))

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        j = int(np.clip((x - self.x0) / self.RES, 0, self.nx - 1))
        i = int(np.clip((y - self.y0) / self.RES, 0, self.ny - 1))
        return i, j

    def _mask(self, rect: tuple[float, float, float, float]) -> np.ndarray:
        m = np.zeros_like(self.blocked)
        j0 = int(np.floor((rect[0] - self.x0) / self.RES))
        j1 = int(np.ceil((rect[2] - self.x0) / self.RES))
        i0 = int(np.floor((rect[1] - self.y0) / self.RES))
        i1 = int(np.ceil((rect[3] - self.y0) / self.RES))
        m[max(i0, 0) : max(i1, 0), max(j0, 0) : max(j1, 0)] = True
        return m

    def fits(self, rect: tuple[float, float, float, float], respect_keepout: bool = True) -> bool:
        if (
            rect[0] < self.x0 - 1e-6
            or rect[1] < self.y0 - 1e-6
            or rect[2] > self.x1 + 1e-6
            or rect[3] > self.y1 + 1e-6
        ):
            return False
        m = self._mask((rect[0] - 0.03, rect[1] - 0.03, rect[2] + 0.03, rect[3] + 0.03))
        if (m & self.blocked).any():
            return False
        return not (respect_keepout and (m & self.keepout).any())

    def walkable_if(self, rect: tuple[float, float, float, float]) -> bool:
        """Whether the room's free space stays connected and reaches all doors with ``rect`` blocked."""
        occ = self.blocked | self._mask(rect)
        r = int(np.ceil(ROBOT_CLEAR_M / self.RES))
        yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
        disk = (xx * xx + yy * yy) <= r * r
        padded = np.pad(occ, r, constant_values=True)
        free = ~ndimage.binary_dilation(padded, structure=disk)[r:-r, r:-r]
        # door cells sit near the wall, so allow them to reach free space through their own opening
        lab, n = ndimage.label(free)
        if n == 0:
            return False
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        main = int(np.argmax(sizes))
        if sizes[main] < 0.6 * free.sum():
            return False
        for i, j in self.door_cells:
            i0, i1 = max(i - 4, 0), min(i + 5, self.ny)
            j0, j1 = max(j - 4, 0), min(j + 5, self.nx)
            if not (lab[i0:i1, j0:j1] == main).any():
                return False
        return True

    def place(self, rect: tuple[float, float, float, float]) -> None:
        self.blocked |= self._mask(rect)

    def wall_slot(
        self, rng: np.random.Generator, w: float, d: float
    ) -> tuple[tuple[float, float], str] | None:
        """A random (origin, facing) with the piece's back against one of the room's walls."""
        side = int(rng.integers(4))
        if side == 0:  # west wall, facing +x
            span = (self.y0 + w, self.y1)
            if span[1] < span[0]:
                return None
            return (self.x0, float(rng.uniform(*span))), "+x"
        if side == 1:  # east wall, facing -x
            span = (self.y0, self.y1 - w)
            if span[1] < span[0]:
                return None
            return (self.x1, float(rng.uniform(*span))), "-x"
        if side == 2:  # south wall, facing +y
            span = (self.x0, self.x1 - w)
            if span[1] < span[0]:
                return None
            return (float(rng.uniform(*span)), self.y0), "+y"
        span = (self.x0 + w, self.x1)  # north wall, facing -y
        if span[1] < span[0]:
            return None
        return (float(rng.uniform(*span)), self.y1), "-y"

    def center_slot(self, rng: np.random.Generator, w: float, d: float) -> tuple[tuple[float, float], str]:
        facing = "+y" if rng.random() < 0.5 else "+x"
        ext_x, ext_y = (w, d) if facing == "+y" else (d, w)
        x = float(rng.uniform(self.x0 + 0.7, max(self.x0 + 0.7, self.x1 - 0.7 - ext_x)))
        y = float(rng.uniform(self.y0 + 0.7, max(self.y0 + 0.7, self.y1 - 0.7 - ext_y)))
        return ((x, y) if facing == "+y" else (x, y + w)), facing


def footprint_of(origin, facing, w, d) -> tuple[float, float, float, float]:
    return _rect(origin, facing, 0.0, 0.0, w, d)
