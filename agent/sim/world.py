"""The scene data model: rooms, doors and instances made of axis-aligned boxes, with a JSON round trip.

All coordinates are in the map frame (x forward, y left, z up, metres); the apartment occupies
``[0, width_m] x [0, depth_m]``. Every renderable thing (floor, wall, ceiling, furniture, small object) is an
:class:`Instance` made of one or more :class:`Part` boxes, and its id is what the renderer writes into the
instance image.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from agent.sim.frame import InstanceMeta

SCENE_FORMAT = "drnav.Scene/1"
RENDER_CHUNK_M = 4.0
"""Longest box edge (x, y) handed to the renderer; longer parts are split (same instance, same look)."""


@dataclass(slots=True)
class Room:
    """A rectangular room ``[x0, x1] x [y0, y1]`` (metres, map frame)."""

    id: int
    room_type: str
    x0: float
    y0: float
    x1: float
    y1: float

    def contains(self, x_m: float, y_m: float) -> bool:
        return self.x0 <= x_m <= self.x1 and self.y0 <= y_m <= self.y1

    @property
    def area_m2(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)


@dataclass(slots=True)
class Door:
    """An opening in the wall between two rooms: the gap rectangle in the floor plan (metres)."""

    room_a: int
    room_b: int
    x0: float
    y0: float
    x1: float
    y1: float
    open_plan: bool = False
    """True for a wide open-plan connection (kitchen to living room) rather than a door."""


@dataclass(slots=True)
class Part:
    """One axis-aligned box of an instance, with its surface appearance."""

    lo: tuple[float, float, float]
    """Minimum corner (x, y, z), metres."""
    hi: tuple[float, float, float]
    """Maximum corner (x, y, z), metres."""
    color: tuple[int, int, int]
    """Base RGB 0-255."""
    texture: int = 1
    """0 flat, 1 fine noise, 2 stripes (grain), 3 coarse blotches, 4 floor tiles."""
    noise: float = 0.04
    """Relative amplitude of the texture."""


@dataclass(slots=True)
class Surface:
    """A horizontal rectangle on which small objects can stand (or, with ``under``, the floor beneath furniture)."""

    x0: float
    y0: float
    x1: float
    y1: float
    z_m: float
    """Height of the supporting plane."""
    under: bool = False
    """True for the free floor under a bed, sofa or table (hidden placements)."""
    clearance_m: float = 1.0
    """Free height above the plane (gap under furniture, shelf spacing)."""


@dataclass(slots=True)
class Instance:
    """A renderable thing. ``kind`` is ``floor``, ``wall``, ``ceiling``, ``furniture`` or ``object``."""

    id: int
    category: str
    kind: str
    room_id: int
    parts: list[Part]
    attributes: dict[str, str] = field(default_factory=dict)
    receptacle_id: int = -1
    """Id of the furniture it stands on / under; -1 for floor, wall or none."""
    support: str = ""
    """``on`` or ``under`` the receptacle (``on`` Floor / Wall when receptacle_id is -1)."""
    hidden: bool = False
    misplaced: bool = False
    surfaces: list[Surface] = field(default_factory=list)
    relations: list[tuple[str, str]] = field(default_factory=list)
    description: str = ""

    @property
    def structural(self) -> bool:
        return self.kind in ("floor", "wall", "ceiling")

    def footprint(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the union of the parts, metres."""
        lo = np.min([p.lo for p in self.parts], axis=0)
        hi = np.max([p.hi for p in self.parts], axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.min([p.lo for p in self.parts], axis=0)
        hi = np.max([p.hi for p in self.parts], axis=0)
        return lo.astype(np.float64), hi.astype(np.float64)

    def center(self) -> np.ndarray:
        lo, hi = self.bounds()
        return (lo + hi) / 2.0


@dataclass(slots=True)
class Scene:
    """A generated apartment."""

    seed: int
    world_priors: str
    width_m: float
    depth_m: float
    rooms: list[Room]
    doors: list[Door]
    instances: list[Instance]
    wall_height_m: float = 2.5
    _arrays: dict | None = field(default=None, repr=False, compare=False)

    # --- lookup -----------------------------------------------------------------------------------------
    def instance(self, instance_id: int) -> Instance:
        for inst in self.instances:
            if inst.id == instance_id:
                return inst
        raise KeyError(f"no instance {instance_id}")

    def by_category(self, category: str) -> list[Instance]:
        return [i for i in self.instances if i.category == category]

    def objects(self) -> list[Instance]:
        return [i for i in self.instances if i.kind == "object"]

    def furniture(self) -> list[Instance]:
        return [i for i in self.instances if i.kind == "furniture"]

    def room_at(self, x_m: float, y_m: float) -> Room | None:
        for r in self.rooms:
            if r.contains(x_m, y_m):
                return r
        return None

    def next_id(self) -> int:
        return max((i.id for i in self.instances), default=-1) + 1

    def meta(self, instance_id: int) -> InstanceMeta:
        """The :class:`InstanceMeta` of one instance."""
        inst = self.instance(instance_id)
        room = self.rooms[inst.room_id] if 0 <= inst.room_id < len(self.rooms) else None
        return InstanceMeta(
            id=inst.id,
            category=inst.category,
            attributes=dict(inst.attributes),
            relations=[tuple(r) for r in inst.relations],
            room_type=room.room_type if room else "",
            room_id=inst.room_id,
            structural=inst.structural,
            hidden=inst.hidden,
            description=inst.description,
        )

    def metas(self) -> dict[int, InstanceMeta]:
        if self._arrays is None or "metas" not in self._arrays:
            self.render_arrays()
        return self._arrays["metas"]  # type: ignore[index]

    def invalidate(self) -> None:
        """Drop cached arrays after editing instances."""
        self._arrays = None

    # --- renderer input ---------------------------------------------------------------------------------
    def render_arrays(self) -> dict[str, np.ndarray]:
        """Flat box arrays for the renderer: ``lo``/``hi`` (N, 3) float64, ``inst`` (N,) int32, ``color``
        (N, 3) float32 in 0..1, ``tex`` (N,) int32, ``noise`` (N,) float32. Cached until :meth:`invalidate`."""
        if self._arrays is not None and "lo" in self._arrays:
            return self._arrays
        parts = [
            (inst.id, q) for inst in self.instances for p in inst.parts for q in _chunks(p, RENDER_CHUNK_M)
        ]
        n = len(parts)
        lo = np.zeros((n, 3), np.float64)
        hi = np.zeros((n, 3), np.float64)
        ids = np.zeros(n, np.int32)
        color = np.zeros((n, 3), np.float32)
        tex = np.zeros(n, np.int32)
        noise = np.zeros(n, np.float32)
        for k, (iid, p) in enumerate(parts):
            lo[k] = p.lo
            hi[k] = p.hi
            ids[k] = iid
            color[k] = np.asarray(p.color, np.float32) / 255.0
            tex[k] = p.texture
            noise[k] = p.noise
        metas = {inst.id: None for inst in self.instances}
        self._arrays = {"lo": lo, "hi": hi, "inst": ids, "color": color, "tex": tex, "noise": noise}
        self._arrays["metas"] = {iid: self.meta(iid) for iid in metas}  # type: ignore[assignment]
        return self._arrays

    # --- JSON ---------------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": SCENE_FORMAT,
            "seed": self.seed,
            "world_priors": self.world_priors,
            "width_m": self.width_m,
            "depth_m": self.depth_m,
            "wall_height_m": self.wall_height_m,
            "rooms": [asdict(r) for r in self.rooms],
            "doors": [asdict(d) for d in self.doors],
            "instances": [_instance_to_dict(i) for i in self.instances],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_dict(cls, d: dict) -> Scene:
        if d.get("format") != SCENE_FORMAT:
            raise ValueError(f"not a {SCENE_FORMAT} document (format={d.get('format')!r})")
        return cls(
            seed=int(d["seed"]),
            world_priors=str(d["world_priors"]),
            width_m=float(d["width_m"]),
            depth_m=float(d["depth_m"]),
            wall_height_m=float(d["wall_height_m"]),
            rooms=[Room(**r) for r in d["rooms"]],
            doors=[Door(**x) for x in d["doors"]],
            instances=[instance_from_dict(i) for i in d["instances"]],
        )

    @classmethod
    def from_json(cls, s: str) -> Scene:
        return cls.from_dict(json.loads(s))


def _chunks(p: Part, chunk_m: float) -> list[Part]:
    """Split a long box into pieces no longer than ``chunk_m`` along x and y: the renderer's per-box nearest
    depth is then a tight bound, so big walls and floors stop costing a test on every pixel behind them."""
    nx = max(1, int(np.ceil((p.hi[0] - p.lo[0]) / chunk_m - 1e-9)))
    ny = max(1, int(np.ceil((p.hi[1] - p.lo[1]) / chunk_m - 1e-9)))
    if nx == 1 and ny == 1:
        return [p]
    xs = np.linspace(p.lo[0], p.hi[0], nx + 1)
    ys = np.linspace(p.lo[1], p.hi[1], ny + 1)
    return [
        Part(
            (float(xs[a]), float(ys[b]), p.lo[2]),
            (float(xs[a + 1]), float(ys[b + 1]), p.hi[2]),
            p.color,
            p.texture,
            p.noise,
        )
        for a in range(nx)
        for b in range(ny)
    ]


def _instance_to_dict(i: Instance) -> dict:
    d = asdict(i)
    d["relations"] = [list(r) for r in i.relations]
    return d


def instance_from_dict(d: dict) -> Instance:
    """Rebuild an :class:`Instance` from its ``asdict`` form (lists become tuples where the type says so)."""
    parts = [
        Part(
            lo=tuple(p["lo"]),
            hi=tuple(p["hi"]),
            color=tuple(p["color"]),
            texture=int(p["texture"]),
            noise=float(p["noise"]),
        )
        for p in d["parts"]
    ]
    return Instance(
        id=int(d["id"]),
        category=d["category"],
        kind=d["kind"],
        room_id=int(d["room_id"]),
        parts=parts,  # type: ignore[arg-type]
        attributes=dict(d.get("attributes", {})),
        receptacle_id=int(d.get("receptacle_id", -1)),
        support=d.get("support", ""),
        hidden=bool(d.get("hidden", False)),
        misplaced=bool(d.get("misplaced", False)),
        surfaces=[Surface(**s) for s in d.get("surfaces", [])],
        relations=[(str(a), str(b)) for a, b in d.get("relations", [])],
        description=d.get("description", ""),
    )
