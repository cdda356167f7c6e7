"""Floor plans: a rectangular apartment split into 3-7 rectangular rooms on a 0.25 m grid, with doors.

The apartment rectangle is split recursively (a binary space partition) so that each room gets about its
type's share of the area; rooms that share a wall segment of at least 1.4 m are adjacent. Doors follow a
spanning tree of the adjacency graph that prefers living room and hallway as hubs (so the bathroom tends to be a
leaf), and the kitchen is open to an adjacent living room with p about 0.75.
"""

from __future__ import annotations

import numpy as np

from agent.sim.world import Door, Instance, Part, Room

GRID_M = 0.25
WALL_T_M = 0.05
"""Each room owns a wall slab this thick inside its rectangle, so a shared wall is 0.1 m."""
MIN_ROOM_SIDE_M = 2.25
MIN_SHARED_M = 1.4
DOOR_HEIGHT_M = 2.1


def room_types_for(rng: np.random.Generator, n_rooms: int) -> list[str]:
    """Room types of an apartment with ``n_rooms`` rooms (3-7): the core rooms first, then optional ones."""
    if not 3 <= n_rooms <= 7:
        raise ValueError(f"n_rooms must be in 3..7, got {n_rooms}")
    core = ["LivingRoom", "Kitchen", "Bedroom", "Bathroom"]
    if n_rooms == 3:
        return (
            ["LivingRoom", "Kitchen", "Bedroom"]
            if rng.random() < 0.5
            else ["LivingRoom", "Kitchen", "Bathroom"]
        )
    optional = ["Office", "DiningRoom", "Hallway", "Bedroom"]
    rng.shuffle(optional)
    return core + optional[: n_rooms - 4]


def _snap(v: float) -> float:
    return round(v / GRID_M) * GRID_M


def _split(rng, rect, items, out) -> bool:
    """Recursively split ``rect`` (x0, y0, x1, y1) among ``items`` [(type, area)]; False if impossible."""
    x0, y0, x1, y1 = rect
    if len(items) == 1:
        if min(x1 - x0, y1 - y0) < MIN_ROOM_SIDE_M - 1e-9:
            return False
        out.append((items[0][0], rect))
        return True
    w, h = x1 - x0, y1 - y0
    horizontal_cut = w >= h  # cut across the longer side
    total = sum(a for _, a in items)
    ks = list(range(1, len(items)))
    rng.shuffle(ks)
    for k in ks:
        frac = sum(a for _, a in items[:k]) / total
        if horizontal_cut:
            c = _snap(x0 + frac * w)
            a_rect, b_rect = (x0, y0, c, y1), (c, y0, x1, y1)
        else:
            c = _snap(y0 + frac * h)
            a_rect, b_rect = (x0, y0, x1, c), (x0, c, x1, y1)
        mark = len(out)
        if _split(rng, a_rect, items[:k], out) and _split(rng, b_rect, items[k:], out):
            return True
        del out[mark:]
    return False


def layout_rooms(rng: np.random.Generator, types: list[str], area_m2: dict[str, float]) -> list[Room]:
    """Rectangular rooms tiling an apartment; retries with new proportions until every room is wide enough."""
    for _attempt in range(200):
        items = [(t, area_m2[t] * rng.uniform(0.8, 1.25)) for t in types]
        order = list(range(len(items)))
        rng.shuffle(order)
        items = [items[i] for i in order]
        total = sum(a for _, a in items)
        aspect = rng.uniform(1.0, 1.6)
        w = _snap(np.sqrt(total * aspect))
        h = _snap(total / w)
        out: list[tuple[str, tuple[float, float, float, float]]] = []
        if _split(rng, (0.0, 0.0, w, h), items, out):
            return [
                Room(id=i, room_type=t, x0=r[0], y0=r[1], x1=r[2], y1=r[3]) for i, (t, r) in enumerate(out)
            ]
    raise RuntimeError("could not lay out rooms")  # pragma: no cover - 200 tries always suffice in practice


def shared_segment(a: Room, b: Room) -> tuple[str, float, float, float] | None:
    """('x' or 'y', coordinate of the shared wall line, start, end) if the rooms share a wall, else None."""
    for line_a, line_b in ((a.x1, b.x0), (a.x0, b.x1)):
        if abs(line_a - line_b) < 1e-6:
            s0, s1 = max(a.y0, b.y0), min(a.y1, b.y1)
            if s1 - s0 >= MIN_SHARED_M:
                return ("x", line_a, s0, s1)
    for line_a, line_b in ((a.y1, b.y0), (a.y0, b.y1)):
        if abs(line_a - line_b) < 1e-6:
            s0, s1 = max(a.x0, b.x0), min(a.x1, b.x1)
            if s1 - s0 >= MIN_SHARED_M:
                return ("y", line_a, s0, s1)
    return None


def connect_rooms(rng: np.random.Generator, rooms: list[Room], open_p: float) -> list[Door]:
    """Doors along a hub-preferring spanning tree; kitchen-living open plan with probability ``open_p``."""
    hubs = {"LivingRoom", "Hallway"}
    edges = []
    for i in range(len(rooms)):
        for j in range(i + 1, len(rooms)):
            seg = shared_segment(rooms[i], rooms[j])
            if seg is None:
                continue
            ti, tj = rooms[i].room_type, rooms[j].room_type
            wgt = 1.0 if (ti in hubs or tj in hubs) else 2.0
            if "Bathroom" in (ti, tj) and not (ti in hubs or tj in hubs):
                wgt = 4.0
            if {ti, tj} == {"Kitchen", "DiningRoom"}:
                wgt = 0.8
            edges.append((wgt + rng.uniform(0, 0.5), i, j, seg))
    edges.sort(key=lambda e: e[0])
    parent = list(range(len(rooms)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    chosen = []
    for e in edges:
        ra, rb = find(e[1]), find(e[2])
        if ra != rb:
            parent[ra] = rb
            chosen.append(e)
    if len({find(i) for i in range(len(rooms))}) != 1:
        raise RuntimeError("room adjacency graph is not connected")
    # the kitchen-living opening is added even when the tree did not pick that edge
    doors: list[Door] = []
    chosen_pairs = {(e[1], e[2]) for e in chosen}
    for e in edges:
        i, j = e[1], e[2]
        is_kl = {rooms[i].room_type, rooms[j].room_type} == {"Kitchen", "LivingRoom"}
        open_plan = is_kl and rng.random() < open_p
        if (i, j) in chosen_pairs or open_plan:
            doors.append(_door(rng, i, j, e[3], open_plan))
    return doors


def _door(rng, i: int, j: int, seg: tuple[str, float, float, float], open_plan: bool) -> Door:
    axis, line, s0, s1 = seg
    if open_plan:
        a, b = s0 + 0.3, s1 - 0.3
    else:
        width = min(rng.uniform(0.9, 1.1), s1 - s0 - 0.4)
        margin = min(0.35, (s1 - s0 - width) / 2)
        lo_c, hi_c = s0 + margin + width / 2, s1 - margin - width / 2
        c = rng.uniform(lo_c, hi_c) if hi_c > lo_c else lo_c
        a, b = c - width / 2, c + width / 2
    if axis == "x":
        return Door(i, j, line - WALL_T_M, a, line + WALL_T_M, b, open_plan)
    return Door(i, j, a, line - WALL_T_M, b, line + WALL_T_M, open_plan)


def _wall_runs(s0: float, s1: float, gaps: list[tuple[float, float]]) -> list[tuple[float, float]]:
    runs, cur = [], s0
    for g0, g1 in sorted(gaps):
        if g0 > cur:
            runs.append((cur, g0))
        cur = max(cur, g1)
    if cur < s1:
        runs.append((cur, s1))
    return [(a, b) for a, b in runs if b - a > 1e-6]


def structural_instances(
    rooms: list[Room],
    doors: list[Door],
    wall_h: float,
    first_id: int,
    wall_colors: list[tuple[int, int, int]],
    floor_colors: list[tuple[int, int, int]],
) -> list[Instance]:
    """Floor, wall and ceiling instances of every room; walls have gaps (with lintels) at doors."""
    out: list[Instance] = []
    nid = first_id
    for r in rooms:
        out.append(
            Instance(
                nid,
                "Floor",
                "floor",
                r.id,
                [Part((r.x0, r.y0, -0.05), (r.x1, r.y1, 0.0), floor_colors[r.id], 4, 0.08)],
            )
        )
        nid += 1
        parts: list[Part] = []
        wc = wall_colors[r.id]
        t = WALL_T_M
        # (fixed axis, fixed coordinate of the slab's inner/outer faces, span)
        sides = [
            ("x", r.x0, r.x0 + t, r.y0, r.y1, r.x0),
            ("x", r.x1 - t, r.x1, r.y0, r.y1, r.x1),
            ("y", r.y0, r.y0 + t, r.x0, r.x1, r.y0),
            ("y", r.y1 - t, r.y1, r.x0, r.x1, r.y1),
        ]
        for axis, c0, c1, s0, s1, line in sides:
            gaps, lintel = [], []
            for d in doors:
                if r.id not in (d.room_a, d.room_b):
                    continue
                if axis == "x" and d.x0 - 1e-6 <= line <= d.x1 + 1e-6 and (d.x1 - d.x0) < 0.2:
                    gaps.append((d.y0, d.y1))
                    lintel.append((d.y0, d.y1, d.open_plan))
                elif axis == "y" and d.y0 - 1e-6 <= line <= d.y1 + 1e-6 and (d.y1 - d.y0) < 0.2:
                    gaps.append((d.x0, d.x1))
                    lintel.append((d.x0, d.x1, d.open_plan))
            for a, b in _wall_runs(s0, s1, gaps):
                lo, hi = ((c0, a, 0.0), (c1, b, wall_h)) if axis == "x" else ((a, c0, 0.0), (b, c1, wall_h))
                parts.append(Part(lo, hi, wc, 1, 0.03))
            for a, b, open_plan in lintel:
                z0 = wall_h - 0.15 if open_plan else DOOR_HEIGHT_M
                lo, hi = ((c0, a, z0), (c1, b, wall_h)) if axis == "x" else ((a, c0, z0), (b, c1, wall_h))
                parts.append(Part(lo, hi, wc, 1, 0.03))
        out.append(Instance(nid, "Wall", "wall", r.id, parts))
        nid += 1
        out.append(
            Instance(
                nid,
                "Ceiling",
                "ceiling",
                r.id,
                [Part((r.x0, r.y0, wall_h), (r.x1, r.y1, wall_h + 0.05), (225, 225, 220), 0, 0.0)],
            )
        )
        nid += 1
    return out
