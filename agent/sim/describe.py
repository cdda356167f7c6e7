"""Spatial relations and natural-language descriptions, derived from where instances ended up."""

from __future__ import annotations

import numpy as np

from agent.sim.catalog import words
from agent.sim.world import Scene

NEAR_M = 1.0
"""Centre distance within which another object counts as ``near``."""


def _article_phrase(cat: str) -> str:
    return f"the {words(cat)}"


def finalize(scene: Scene) -> None:
    """Recompute every instance's relations and description (call after any edit of the scene)."""
    by_id = {i.id: i for i in scene.instances}
    rooms = scene.rooms
    movable = [i for i in scene.instances if i.kind in ("object", "furniture")]
    centers = {i.id: i.center() for i in movable}
    for inst in scene.instances:
        room_type = rooms[inst.room_id].room_type if 0 <= inst.room_id < len(rooms) else ""
        rel: list[tuple[str, str]] = []
        if inst.kind == "object":
            if inst.receptacle_id >= 0 and inst.receptacle_id in by_id:
                rel.append((inst.support or "on", by_id[inst.receptacle_id].category))
            else:
                wall_hung = inst.bounds()[0][2] > 0.3
                rel.append(("on", "Wall" if wall_hung else "Floor"))
            near = _nearest(inst.id, inst.category, inst.receptacle_id, inst.room_id, movable, centers)
            if near is not None:
                rel.append(("near", near))
        if room_type:
            rel.append(("in", room_type))
        inst.relations = rel
        inst.description = describe(inst.category, inst.attributes, rel, inst.kind)
    scene.invalidate()


def _nearest(iid, cat, receptacle_id, room_id, movable, centers) -> str | None:
    me = centers[iid]
    best, best_d = None, NEAR_M
    for other in movable:
        if other.id in (iid, receptacle_id) or other.category == cat or other.room_id != room_id:
            continue
        # prefer small objects; furniture counts only when it is not what the object stands on
        d = float(np.linalg.norm(centers[other.id][:2] - me[:2]))
        if other.kind == "furniture":
            d += 0.3
        if d < best_d:
            best, best_d = other.category, d
    return best


def describe(
    category: str, attributes: dict[str, str], relations: list[tuple[str, str]], kind: str = "object"
) -> str:
    """E.g. ``"small red mug on the desk near the laptop"``."""
    head = " ".join(
        x for x in (attributes.get("size", ""), attributes.get("color", ""), words(category)) if x
    )
    if kind != "object":
        room = next((b for a, b in relations if a == "in"), "")
        return f"{head} in the {words(room)}" if room else head
    tail = []
    for a, b in relations:
        if a in ("on", "under"):
            tail.append(f"{a} {_article_phrase(b)}")
        elif a == "near":
            tail.append(f"near {_article_phrase(b)}")
    return " ".join([head, *tail])


def appearance_phrase(attributes: dict[str, str], category: str) -> str:
    """Attribute-only description (PASTURE appearance split), e.g. ``"small red ceramic mug"``."""
    return " ".join(
        x
        for x in (
            attributes.get("size", ""),
            attributes.get("color", ""),
            attributes.get("material", ""),
            words(category),
        )
        if x
    )


def spatial_phrase(category: str, relations: list[tuple[str, str]]) -> str:
    """Relation-only description (PASTURE spatial / hidden splits), e.g. ``"mug on the desk near the laptop"``."""
    tail = [
        f"{a} {_article_phrase(b)}" if a != "near" else f"near {_article_phrase(b)}"
        for a, b in relations
        if a in ("on", "under", "near")
    ]
    return " ".join([words(category), *tail])
