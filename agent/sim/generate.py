"""``generate_scene(seed)``: a furnished, populated apartment, deterministic from the seed.

Order (ProcTHOR style): room types -> floor plan -> doors -> walls -> anchor furniture per room, then optional
pieces -> small objects from the placement priors (misplacements, hidden placements, a few uncommon objects) ->
relations and descriptions -> reachability check (every room's floor is reachable by the robot from every other
room). A seed whose layout fails the check is re-rolled deterministically.
"""

from __future__ import annotations

import json
import logging
from functools import lru_cache
from importlib import resources

import numpy as np

from agent.sim.catalog import FURNITURE_COLORS, UNCOMMON_OBJECTS
from agent.sim.describe import finalize
from agent.sim.floorplan import WALL_T_M, connect_rooms, layout_rooms, room_types_for, structural_instances
from agent.sim.furniture import FURNITURE_DIMS, RoomPacker, build_furniture, footprint_of
from agent.sim.objects import ObjectPlacer, Slot, object_dims, sample_attributes
from agent.sim.occupancy import build_occupancy, main_component
from agent.sim.world import Instance, Room, Scene

log = logging.getLogger(__name__)

WORLD_PRIORS = ("default", "shuffled")
WALL_HEIGHT_M = 2.5
WALL_COLORS = [
    (232, 226, 214),
    (214, 224, 232),
    (226, 232, 214),
    (236, 218, 210),
    (220, 220, 220),
    (240, 234, 200),
]
FLOOR_COLORS = [(150, 108, 70), (172, 132, 92), (112, 82, 56)]
TILE_COLORS = [(214, 214, 208), (190, 200, 212), (200, 190, 170)]


@lru_cache(maxsize=1)
def _priors() -> dict:
    text = resources.files("agent.sim").joinpath("data/placement_priors.json").read_text()
    return json.loads(text)


def generate_scene(seed: int, *, world_priors: str = "default", n_rooms: int | None = None) -> Scene:
    """A new apartment from ``seed``. ``world_priors="shuffled"`` ignores room type for small objects.

    ``n_rooms`` (3-7) fixes the room count; by default it is drawn from the seed.
    """
    if world_priors not in WORLD_PRIORS:
        raise ValueError(f"world_priors must be one of {WORLD_PRIORS}, got {world_priors!r}")
    if not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    for attempt in range(50):
        rng = np.random.default_rng([seed, attempt, 0xD8A7])
        scene = _try_generate(rng, seed, world_priors, n_rooms)
        if scene is not None:
            return scene
        log.debug("scene seed %d attempt %d failed the reachability check", seed, attempt)
    raise RuntimeError(f"no reachable layout for seed {seed}")  # pragma: no cover


def _try_generate(
    rng: np.random.Generator, seed: int, world_priors: str, n_rooms: int | None
) -> Scene | None:
    pri = _priors()
    n = int(n_rooms) if n_rooms is not None else int(rng.integers(3, 8))
    types = room_types_for(rng, n)
    rooms = layout_rooms(rng, types, pri["room_area_m2"])
    doors = connect_rooms(rng, rooms, float(pri["kitchen_living_open_p"]))
    width = max(r.x1 for r in rooms)
    depth = max(r.y1 for r in rooms)
    wall_colors = [WALL_COLORS[int(rng.integers(len(WALL_COLORS)))] for _ in rooms]
    floor_colors = [
        (TILE_COLORS if r.room_type in ("Bathroom", "Kitchen") else FLOOR_COLORS)[int(rng.integers(3))]
        for r in rooms
    ]
    instances: list[Instance] = structural_instances(
        rooms, doors, WALL_HEIGHT_M, 0, wall_colors, floor_colors
    )
    packers = {r.id: RoomPacker(r, doors, WALL_T_M) for r in rooms}
    furniture = _furnish(rng, rooms, packers, pri, len(instances))
    instances += furniture
    objects = _populate(rng, rooms, furniture, packers, pri, world_priors, len(instances))
    instances += objects
    scene = Scene(seed, world_priors, float(width), float(depth), rooms, doors, instances, WALL_HEIGHT_M)
    finalize(scene)
    return scene if is_reachable(scene) else None


def _furnish(rng, rooms, packers, pri, first_id: int) -> list[Instance]:
    out: list[Instance] = []
    nid = first_id
    for room in rooms:
        spec = pri["furniture"][room.room_type]
        wanted = list(spec["anchors"]) + [c for c, p in spec["optional"].items() if rng.random() < p]
        color = str(rng.choice(FURNITURE_COLORS))
        for k, cat in enumerate(wanted):
            anchor = k < len(spec["anchors"])
            inst = _place_piece(
                rng,
                nid,
                cat,
                room,
                packers[room.id],
                color,
                tries=60 if anchor else 25,
                near=[f for f in out if f.room_id == room.id],
            )
            if inst is not None:
                out.append(inst)
                nid += 1
    return out


def _place_piece(
    rng, iid, cat, room, pk: RoomPacker, color, tries: int, near: list[Instance]
) -> Instance | None:
    (w0, w1), (d0, d1), h, mode = FURNITURE_DIMS[cat]
    material = "fabric" if cat in ("Sofa", "Bed") else ("stone" if cat == "Counter" else "wood")
    piece_color = color if cat not in ("Fridge", "Stove", "Toilet", "Sink", "Bathtub") else "white"
    if cat == "Sofa":
        piece_color = str(rng.choice(["gray", "blue", "brown", "green", "red"]))
    for t in range(tries):
        w, d = float(rng.uniform(w0, w1)), float(rng.uniform(d0, d1))
        if mode == "center":
            origin, facing = pk.center_slot(rng, w, d)
            sofa = next((f for f in near if f.category == "Sofa"), None)
            if cat == "CoffeeTable" and sofa is not None and t < tries // 2:
                sx0, sy0, sx1, sy1 = sofa.footprint()
                cx, cy = (sx0 + sx1) / 2, (sy0 + sy1) / 2
                # in front of the sofa, 0.45 m gap, same orientation
                if sx1 - sx0 > sy1 - sy0:
                    y = sy1 + 0.45 if sy0 - pk.y0 < 0.2 else sy0 - 0.45 - d
                    origin, facing = (cx - w / 2, y), "+y"
                else:
                    x = sx1 + 0.45 if sx0 - pk.x0 < 0.2 else sx0 - 0.45 - d
                    origin, facing = (x, cy + w / 2), "+x"
        else:
            slot = pk.wall_slot(rng, w, d)
            if slot is None:
                continue
            origin, facing = slot
        rect = footprint_of(origin, facing, w, d)
        if not pk.fits(rect) or not pk.walkable_if(rect):
            continue
        pk.place(rect)
        return build_furniture(iid, cat, room.id, origin, facing, w, d, h, piece_color, material)
    return None


def _weights(cat: str, slots: list[Slot], rooms, pri, world_priors: str) -> np.ndarray:
    at = pri["objects"][cat]["at"]
    wall_only = all(r == "Wall" for r, _, _ in at)
    out = np.zeros(len(slots))
    for k, s in enumerate(slots):
        rec_cat = s.receptacle.category if s.receptacle is not None else s.kind
        if world_priors == "shuffled":
            # control world: room type carries no information; wall-hung things stay on walls
            out[k] = 1.0 if ((rec_cat == "Wall") == wall_only) else 0.0
            continue
        rt = rooms[s.room_id].room_type
        out[k] = sum(wt for r, room, wt in at if r == rec_cat and room in ("*", rt))
    return out


def _populate(rng, rooms, furniture, packers, pri, world_priors: str, first_id: int) -> list[Instance]:
    placer = ObjectPlacer(rng, rooms, furniture, packers)
    slots = placer.slots()
    uncommon = set(rng.choice(UNCOMMON_OBJECTS, size=3, replace=False).tolist())
    under_slots = [Slot("furniture", f.room_id, f) for f in furniture if any(s.under for s in f.surfaces)]
    out: list[Instance] = []
    nid = first_id
    mis_p, hid_p = float(pri["misplaced_fraction"]), float(pri["hidden_probability"])
    for cat, spec in pri["objects"].items():
        lo, hi = spec["count"]
        if cat in UNCOMMON_OBJECTS:
            count = 1 if cat in uncommon else 0
        else:
            count = int(rng.integers(lo, hi + 1))
        for _ in range(count):
            attrs = sample_attributes(rng, cat)
            inst = _place_one(
                rng, placer, nid, cat, attrs, slots, under_slots, rooms, pri, world_priors, mis_p, hid_p
            )
            if inst is not None:
                out.append(inst)
                nid += 1
    return out


def _place_one(
    rng: np.random.Generator,
    placer: ObjectPlacer,
    nid: int,
    cat: str,
    attrs: dict[str, str],
    slots: list[Slot],
    under_slots: list[Slot],
    rooms: list[Room],
    pri: dict,
    world_priors: str,
    mis_p: float,
    hid_p: float,
) -> Instance | None:
    w = _weights(cat, slots, rooms, pri, world_priors)
    misplaced = False
    if w.sum() <= 0 or rng.random() < mis_p:
        # misplaced: anywhere plausible = any furniture surface or floor, uniformly
        w = np.array([1.0 if s.kind != "Wall" else 0.0 for s in slots])
        misplaced = world_priors == "default"
    _, _, h = object_dims(cat, attrs)
    if under_slots and rng.random() < hid_p and h < 0.26:
        chosen_room = slots[int(rng.choice(len(slots), p=w / w.sum()))].room_id
        local = [s for s in under_slots if s.room_id == chosen_room] or under_slots
        if world_priors == "shuffled":
            local = under_slots
        slot = local[int(rng.integers(len(local)))]
        inst = placer.place(nid, cat, attrs, slot, hidden=True)
        if inst is not None:
            return inst
    for _ in range(6):
        slot = slots[int(rng.choice(len(slots), p=w / w.sum()))]
        inst = placer.place(nid, cat, attrs, slot, hidden=False)
        if inst is not None:
            inst.misplaced = misplaced
            return inst
    return None


def is_reachable(scene: Scene) -> bool:
    """True when one traversable component touches every room (each room is reachable from every other)."""
    grid = build_occupancy(scene)
    comp = main_component(grid)
    xs, ys = grid.cell_centers()
    for r in scene.rooms:
        inside = (xs > r.x0) & (xs < r.x1) & (ys > r.y0) & (ys < r.y1)
        if not (comp & inside).any():
            return False
    return True
