"""Commonsense priors: where an object is usually found (rooms) and what it is usually found next to.

The default knowledge file is ``agent/policy/data/commonsense.json``, hand-written from general household
knowledge (its ``source`` field says so). The policy reads only that file, an optional LLM, or falls back to
uniform priors; it never reads the simulator's placement tables, or the benchmark would measure a cheat.

Names are matched case- and space-insensitively ("espresso machine" == "EspressoMachine").
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Protocol

log = logging.getLogger(__name__)

ROOM_TYPES: tuple[str, ...] = (
    "Kitchen",
    "LivingRoom",
    "Bedroom",
    "Bathroom",
    "Office",
    "DiningRoom",
    "Hallway",
)


def norm_name(name: str) -> str:
    """Canonical key of an object or room name: lower case, letters and digits only."""
    return re.sub(r"[^a-z0-9]", "", name.lower())


@dataclass(frozen=True, slots=True)
class TargetPriors:
    """Priors for one target: P(found in room) and co-occurrence with other things, each in [0, 1]."""

    target: str
    rooms: dict[str, float]
    """Room type -> belief that the target is in a room of that type."""
    objects: dict[str, float] = field(default_factory=dict)
    """Other object or furniture category -> belief that the target is on or next to it."""
    source: str = "file"
    """``file``, ``llm`` or ``uniform``."""

    def room(self, room_type: str) -> float | None:
        k = norm_name(room_type)
        for r, p in self.rooms.items():
            if norm_name(r) == k:
                return p
        return None

    def obj(self, category: str) -> float | None:
        k = norm_name(category)
        for o, p in self.objects.items():
            if norm_name(o) == k:
                return p
        return None


class PriorSource(Protocol):
    """Something that may know priors for a target; returns None when it does not."""

    def lookup(self, target: str) -> TargetPriors | None: ...


def default_knowledge_path() -> Path:
    return Path(str(resources.files("agent.policy") / "data" / "commonsense.json"))


def _check_prob(where: str, v: object) -> float:
    if not isinstance(v, int | float) or not 0.0 <= float(v) <= 1.0:
        raise ValueError(f"{where}: expected a number in [0, 1], got {v!r}")
    return float(v)


class KnowledgeFile:
    """The co-occurrence tables of one knowledge file."""

    def __init__(self, path: Path | str | None = None):
        self.path = Path(path) if path is not None else default_knowledge_path()
        try:
            doc = json.loads(self.path.read_text(encoding="utf-8"))
        except FileNotFoundError as e:
            raise ValueError(f"knowledge file not found: {self.path}") from e
        except json.JSONDecodeError as e:
            raise ValueError(f"knowledge file {self.path} is not valid JSON: {e}") from e
        for key in ("source", "rooms", "object_room", "object_object"):
            if key not in doc:
                raise ValueError(f"knowledge file {self.path} misses the key {key!r}")
        self.source: str = str(doc["source"])
        self.rooms: list[str] = [str(r) for r in doc["rooms"]]
        self.default_room_prior = _check_prob("default_room_prior", doc.get("default_room_prior", 0.05))
        self._room: dict[str, tuple[str, dict[str, float]]] = {}
        for obj, table in doc["object_room"].items():
            vals = {str(r): _check_prob(f"object_room[{obj}][{r}]", p) for r, p in table.items()}
            self._room[norm_name(obj)] = (obj, vals)
        self._obj: dict[str, dict[str, float]] = {}
        for obj, table in doc["object_object"].items():
            vals = {str(o): _check_prob(f"object_object[{obj}][{o}]", p) for o, p in table.items()}
            self._obj[norm_name(obj)] = vals

    def categories(self) -> list[str]:
        return [name for name, _ in self._room.values()]

    def lookup(self, target: str) -> TargetPriors | None:
        k = norm_name(target)
        if k not in self._room:
            return None
        name, rooms = self._room[k]
        full = {r: rooms.get(r, self.default_room_prior) for r in self.rooms}
        objects = dict(self._obj.get(k, {}))
        # co-occurrence is symmetric: "a mug is near a kettle" also says where a kettle is
        for other, table in self._obj.items():
            for o, p in table.items():
                if norm_name(o) == k and other != k:
                    oname = self._room[other][0] if other in self._room else other
                    objects.setdefault(oname, p)
        return TargetPriors(name, full, objects, "file")
