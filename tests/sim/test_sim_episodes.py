"""Episodes: determinism, solvability, instance-specific splits, JSON datasets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.sim.catalog import ROBOTHOR_TARGETS, UNCOMMON_OBJECTS, words
from agent.sim.episodes import Episode, episode_field, get_episode, load_dataset, make_episode, save_dataset
from agent.sim.occupancy import build_occupancy
from agent.sim.suites import PASTURE_SPLITS, parse_suite, success_min_pixels

CASES = [("robothor", "val")] + [("pasture", s) for s in PASTURE_SPLITS]


def test_episodes_are_deterministic():
    a = make_episode("pasture", "spatial-distract", 3, 2)
    b = make_episode("pasture", "spatial-distract", 3, 2)
    assert a.to_dict() == b.to_dict()
    assert a.build_scene().to_json() == b.build_scene().to_json()
    assert make_episode("pasture", "spatial-distract", 3, 3).to_dict() != a.to_dict()


@pytest.mark.parametrize(("suite", "split"), CASES)
def test_every_episode_is_solvable_and_well_formed(suite, split):
    for index in range(3):
        ep = get_episode(suite, split, 11, index)
        scene = ep.build_scene()
        grid = build_occupancy(scene)
        field = episode_field(ep, scene, grid)
        assert field.goal.any()
        l_m = field.at(ep.start_x_m, ep.start_y_m)
        assert math.isfinite(l_m) and l_m == pytest.approx(ep.geodesic_m)
        assert ep.geodesic_m >= 0.5
        assert grid.is_traversable(ep.start_x_m, ep.start_y_m)
        cats = {scene.instance(t).category for t in ep.target_ids}
        assert cats == {ep.target_category}
        if suite == "robothor":
            assert ep.target_category in ROBOTHOR_TARGETS and not ep.instance_specific
            assert ep.max_steps == 500 and ep.hfov_deg == 79.0 and (ep.width, ep.height) == (640, 480)
            assert ep.start_tilt_rad == pytest.approx(math.radians(-30))
        else:
            assert ep.max_steps == 250 and ep.hfov_deg == 90.0


def test_instance_splits_describe_one_instance_and_distractors_differ():
    for index in range(4):
        ep = make_episode("pasture", "appearance-distract", 0, index)
        scene = ep.build_scene()
        (tid,) = ep.target_ids
        target = scene.instance(tid)
        others = [o for o in scene.objects() if o.category == target.category and o.id != tid]
        assert ep.instance_specific and others
        assert all(o.attributes["color"] != target.attributes["color"] for o in others)
        assert target.attributes["color"] in ep.description
    for index in range(4):
        ep = make_episode("pasture", "spatial-distract", 0, index)
        scene = ep.build_scene()
        target = scene.instance(ep.target_ids[0])
        rec = scene.instance(target.receptacle_id).category
        assert f"on the {words(rec)}" in ep.description
        others = [o for o in scene.objects() if o.category == target.category and o.id != target.id]
        assert others and all(scene.instance(o.receptacle_id).category != rec for o in others)
    for index in range(3):
        ep = make_episode("pasture", "hidden", 0, index)
        scene = ep.build_scene()
        target = scene.instance(ep.target_ids[0])
        assert target.hidden and "under the" in ep.description
        assert not [o for o in scene.objects() if o.category == target.category and o.id != target.id]
        epd = make_episode("pasture", "hidden-distract", 0, index)
        sd = epd.build_scene()
        t2 = sd.instance(epd.target_ids[0])
        others = [o for o in sd.objects() if o.category == t2.category and o.id != t2.id]
        assert t2.hidden and others and not any(o.hidden for o in others)


def test_uncommon_split_targets_uncommon_categories():
    cats = {make_episode("pasture", "uncommon", 0, i).target_category for i in range(5)}
    assert cats <= set(UNCOMMON_OBJECTS)


def test_dataset_json_round_trip(tmp_path):
    eps = [make_episode("robothor", "val", 0, i) for i in range(2)]
    save_dataset(tmp_path / "d.json", eps)
    back = load_dataset(tmp_path / "d.json")
    assert [e.to_dict() for e in back] == [e.to_dict() for e in eps]
    assert isinstance(back[0], Episode)


def test_cache_returns_the_same_episode():
    a = get_episode("pasture", "uncommon", 5, 0)
    b = get_episode("pasture", "uncommon", 5, 0)
    assert a.to_dict() == b.to_dict() == make_episode("pasture", "uncommon", 5, 0).to_dict()


def test_parse_suite_and_k():
    assert parse_suite("robothor")[1] == ["val"]
    assert parse_suite("pasture")[1] == list(PASTURE_SPLITS)
    assert parse_suite("pasture:hidden")[1] == ["hidden"]
    for bad in ("habitat", "pasture:nope", "robothor:hidden"):
        with pytest.raises(ValueError):
            parse_suite(bad)
    assert success_min_pixels(640, 480) == 10
    assert success_min_pixels(64, 48) == 1


def test_start_region_excludes_cells_within_reach_of_the_target():
    ep = make_episode("robothor", "val", 2, 0)
    scene = ep.build_scene()
    grid = build_occupancy(scene)
    field = episode_field(ep, scene, grid)
    assert not field.in_goal(ep.start_x_m, ep.start_y_m)
    assert np.isfinite(field.dist_m[field.goal]).all()


def test_an_episode_that_no_longer_reproduces_its_scene_is_refused():
    ep = make_episode("pasture", "hidden", 0, 1)
    assert len(ep.scene_digest) == 40
    ep.build_scene()
    ep.scene_digest = "0" * 40
    with pytest.raises(ValueError, match="different simulator version"):
        ep.build_scene()
