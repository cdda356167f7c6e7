"""World generation: determinism, JSON round trip, plausibility of layout and placements."""

from __future__ import annotations

import json
from collections import Counter
from importlib import resources

import numpy as np
import pytest

from agent.sim import Scene, generate_scene
from agent.sim.catalog import RECEPTACLES, ROBOTHOR_TARGETS, SMALL_OBJECTS, UNCOMMON_OBJECTS
from agent.sim.generate import is_reachable

SEEDS = list(range(12))


@pytest.fixture(scope="module")
def scenes() -> list[Scene]:
    return [generate_scene(s) for s in SEEDS]


def test_same_seed_same_scene_and_different_seeds_differ():
    a, b, c = generate_scene(7), generate_scene(7), generate_scene(8)
    assert a.to_json() == b.to_json()
    assert a.to_json() != c.to_json()


def test_json_round_trip_is_exact(scenes):
    for s in scenes[:4]:
        back = Scene.from_json(s.to_json())
        assert back.to_json() == s.to_json()
        assert back.metas() == s.metas()


def test_from_json_rejects_other_documents():
    with pytest.raises(ValueError, match="drnav.Scene/1"):
        Scene.from_json(json.dumps({"format": "something-else"}))


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="world_priors"):
        generate_scene(1, world_priors="upside-down")
    with pytest.raises(ValueError, match="seed"):
        generate_scene(-3)


def test_room_counts_types_and_reachability(scenes):
    counts = set()
    for s in scenes:
        types = [r.room_type for r in s.rooms]
        counts.add(len(types))
        assert 3 <= len(types) <= 7
        assert "Kitchen" in types and "LivingRoom" in types
        assert is_reachable(s)
        # rooms tile the apartment without overlap
        area = sum(r.area_m2 for r in s.rooms)
        assert area == pytest.approx(s.width_m * s.depth_m)
    assert len(counts) >= 3  # the seed varies the room count


def test_doors_are_0_9_to_1_1_m_and_kitchen_living_mostly_open():
    open_pairs, kl_pairs = 0, 0
    for seed in range(40):
        s = generate_scene(seed, n_rooms=4)
        for d in s.doors:
            width = max(d.x1 - d.x0, d.y1 - d.y0)
            types = {s.rooms[d.room_a].room_type, s.rooms[d.room_b].room_type}
            if d.open_plan:
                assert types == {"Kitchen", "LivingRoom"}
            else:
                assert 0.85 <= width <= 1.1 + 1e-9
        kitchen = next(r for r in s.rooms if r.room_type == "Kitchen")
        living = next(r for r in s.rooms if r.room_type == "LivingRoom")
        from agent.sim.floorplan import shared_segment

        if shared_segment(kitchen, living) is not None:
            kl_pairs += 1
            open_pairs += any(d.open_plan for d in s.doors)
    assert kl_pairs >= 10
    assert 0.5 <= open_pairs / kl_pairs <= 0.95


def test_rooms_hold_their_anchor_furniture(scenes):
    anchors = {
        "Kitchen": "Fridge",
        "Bedroom": "Bed",
        "Bathroom": "Toilet",
        "LivingRoom": "Sofa",
        "Office": "Desk",
    }
    hits, total = 0, 0
    for s in scenes:
        for r in s.rooms:
            if r.room_type in anchors:
                total += 1
                hits += any(f.category == anchors[r.room_type] and f.room_id == r.id for f in s.furniture())
    assert hits / total >= 0.9
    cats = {f.category for s in scenes for f in s.furniture()}
    assert cats <= set(RECEPTACLES)
    assert len(cats) >= 13


def test_catalog_has_30_plus_small_categories_with_robothor_targets():
    assert len(SMALL_OBJECTS) >= 30
    assert set(ROBOTHOR_TARGETS) <= set(SMALL_OBJECTS)
    assert {"EspressoMachine", "GingerbreadHouse", "WoodenToyPlane", "ElectricGuitar"} <= set(
        UNCOMMON_OBJECTS
    )


def test_priors_file_states_its_source_and_covers_the_catalog():
    pri = json.loads(resources.files("agent.sim").joinpath("data/placement_priors.json").read_text())
    assert "common household knowledge" in pri["source"]
    assert set(pri["objects"]) == set(SMALL_OBJECTS)


def test_objects_have_attributes_relations_and_descriptions(scenes):
    for s in scenes:
        by_id = {i.id: i for i in s.instances}
        for o in s.objects():
            assert set(o.attributes) == {"color", "size", "material"}
            assert o.attributes["color"] in SMALL_OBJECTS[o.category].colors
            rel = dict((a, b) for a, b in o.relations if a != "near")
            assert rel["in"] == s.rooms[o.room_id].room_type
            if o.receptacle_id >= 0:
                assert rel[o.support] == by_id[o.receptacle_id].category
            assert o.description.split()[0] in ("small", "medium", "large")


def test_robothor_targets_are_common(scenes):
    present = Counter(c for s in scenes for c in {o.category for o in s.objects()})
    for cat in ROBOTHOR_TARGETS:
        assert present[cat] >= len(scenes) // 2, cat


def test_hidden_objects_are_under_furniture(scenes):
    n = 0
    for s in scenes:
        for o in s.objects():
            if not o.hidden:
                continue
            n += 1
            rec = s.instance(o.receptacle_id)
            # tables' open sides show the floor beneath from anywhere, so only plinthed beds and sofas hide
            assert o.support == "under" and rec.category in ("Bed", "Sofa")
            ox0, oy0, ox1, oy1 = o.footprint()
            fx0, fy0, fx1, fy1 = rec.footprint()
            assert fx0 <= ox0 and ox1 <= fx1 and fy0 <= oy0 and oy1 <= fy1
            assert o.bounds()[1][2] <= 0.18 - 0.06 + 1e-9  # below the bed plinth's top, with margin
    assert n >= 5


def test_misplaced_fraction_is_about_5_to_10_percent():
    objs = [o for seed in range(30) for o in generate_scene(seed).objects()]
    frac = sum(o.misplaced for o in objs) / len(objs)
    assert 0.03 <= frac <= 0.12


def _kitchen_share(world_priors: str, cats=("Apple", "Bowl", "Pot", "Toaster", "Cup", "Plate")) -> float:
    hits = total = 0
    for seed in range(25):
        s = generate_scene(seed, world_priors=world_priors)
        for o in s.objects():
            if o.category in cats:
                total += 1
                hits += s.rooms[o.room_id].room_type == "Kitchen"
    return hits / total


def test_shuffled_world_breaks_room_priors():
    default, shuffled = _kitchen_share("default"), _kitchen_share("shuffled")
    assert default > 0.6
    assert shuffled < default - 0.3
    s = generate_scene(3, world_priors="shuffled")
    assert s.world_priors == "shuffled" and is_reachable(s)


def test_every_instance_id_is_unique_and_rendered_boxes_are_valid(scenes):
    for s in scenes[:4]:
        ids = [i.id for i in s.instances]
        assert len(ids) == len(set(ids))
        arr = s.render_arrays()
        assert np.all(arr["hi"] >= arr["lo"])
        metas = s.metas()
        floors = [m for m in metas.values() if m.category == "Floor"]
        assert len(floors) == len(s.rooms) and all(m.structural and m.room_type for m in floors)
