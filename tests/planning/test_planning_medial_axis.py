"""Medial-axis additions: endpoint choice by cost, clearance-aware weights, clearance-bounded shortcuts, and the
exact vectorised segment helpers they rely on."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from agent.planning import Costmap, get_planner
from agent.planning.grid_ops import line_of_sight, segment_cells, segments_clear, segments_min
from agent.planning.metrics import path_stats
from agent.planning.skeleton_ends import clearance_shortcut, clearance_shortcut_indices
from tests.planning.helpers import assert_valid_path, components4, costmap_from_state, passable
from tests.planning.test_planning_properties import random_obstacle_map

EXAMPLES = int(os.environ.get("DRNAV_PLANNING_EXAMPLES", "30"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), pts=st.integers(0, 2**31 - 1))
def test_vectorised_segments_agree_with_the_scalar_walk(seed: int, pts: int) -> None:
    trav = np.random.default_rng(seed).random((20, 24)) > 0.25
    rng = np.random.default_rng(pts)
    # random points, plus cell centres and grid corners (the ambiguous cases)
    p0 = rng.uniform(-1, 25, (60, 2))
    p1 = rng.uniform(-1, 25, (60, 2))
    p0[:20] = np.floor(p0[:20]) + 0.5
    p1[10:30] = np.floor(p1[10:30])
    values = np.random.default_rng(seed + 1).random(trav.shape)
    vis = segments_clear(trav, p0, p1)
    mins = segments_min(values, p0, p1)
    for k in range(len(p0)):
        assert vis[k] == line_of_sight(trav, p0[k], p1[k]), (p0[k], p1[k])
        cells = segment_cells(p0[k], p1[k])
        inside = (cells >= 0).all() and (cells[:, 0] < 20).all() and (cells[:, 1] < 24).all()
        if inside:
            assert mins[k] == values[cells[:, 0], cells[:, 1]].min(), (p0[k], p1[k])
        else:
            assert mins[k] == -np.inf


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), frac=st.sampled_from([0.5, 0.8, 0.95, 1.0]), skip=st.integers(2, 40))
def test_clearance_shortcut_keeps_the_stated_clearance_bound(seed: int, frac: float, skip: int) -> None:
    """Every shortcut's minimum clearance (over the cells it crosses) is at least ``frac`` times the minimum
    clearance of the chain points it replaces, and the result is still a clear path along the chain."""
    cm = costmap_from_state(random_obstacle_map(seed, unknown=False), res_m=0.1)
    ok = passable(cm)
    clear = ndimage.distance_transform_edt(cm.cost != 254) * cm.res_m
    lab = components4(cm)
    assume(lab.max() > 0)
    comp = lab == np.bincount(lab.ravel())[1:].argmax() + 1
    # a connected chain: an FMM-free random walk through the component's cells, 4-connected
    cells = np.argwhere(comp)
    rng = np.random.default_rng(seed)
    cur = cells[rng.integers(len(cells))]
    chain = [cur]
    for _ in range(80):
        steps = [cur + d for d in ((0, 1), (1, 0), (0, -1), (-1, 0))]
        steps = [
            s for s in steps if 0 <= s[0] < comp.shape[0] and 0 <= s[1] < comp.shape[1] and comp[tuple(s)]
        ]
        cur = steps[rng.integers(len(steps))]
        chain.append(cur)
    chain_uv = np.asarray(chain, dtype=np.float64)[:, ::-1] + 0.5
    keep = clearance_shortcut_indices(ok, clear, chain_uv, frac, skip)
    assert keep[0] == 0 and keep[-1] == len(chain_uv) - 1 and (np.diff(keep) >= 1).all()
    assert np.array_equal(clearance_shortcut(ok, clear, chain_uv, frac, skip), chain_uv[keep])
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        assert b - a <= skip
        assert line_of_sight(ok, chain_uv[a], chain_uv[b])
        if b - a > 1:
            cross = segment_cells(chain_uv[a], chain_uv[b])
            replaced = np.floor(chain_uv[a : b + 1]).astype(int)
            bound = frac * clear[replaced[:, 1], replaced[:, 0]].min()
            assert clear[cross[:, 0], cross[:, 1]].min() >= bound - 1e-12


def test_endpoint_choice_by_cost_skips_the_walk_to_the_nearest_skeleton_cell() -> None:
    """In a 2 m wide corridor with start and goal near opposite walls, the nearest skeleton cells are the feet
    of the perpendiculars to the centre line: the paper's choice walks 0.65 m sideways at each end. Choosing
    p_entry / p_exit by total cost joins the centre line at an angle, clearly shorter and still valid."""
    s = np.full((50, 210), 100, np.int8)
    s[5:45, 5:205] = 0  # the corridor: y 0.25 .. 2.25 m, spine at y = 1.25 m
    cm = costmap_from_state(s)
    start, goal = (1.5, 0.6), (8.5, 1.9)
    near = get_planner("medial-axis", endpoint_choice="nearest").plan(cm, start, goal)
    cost = get_planner("medial-axis").plan(cm, start, goal)
    assert near.ok and cost.ok
    assert_valid_path(cm, near.path_xy_m, start, goal)
    assert_valid_path(cm, cost.path_xy_m, start, goal)
    assert cost.length_m < near.length_m - 0.3, (cost.length_m, near.length_m)
    fmm = get_planner("fmm").plan(cm, start, goal)
    assert path_stats(cm, cost.path_xy_m).mean_clearance_m > path_stats(cm, fmm.path_xy_m).mean_clearance_m


def test_clearance_weight_prefers_the_wide_corridor() -> None:
    """Two ways round a block: a 1.6 m corridor (shorter) and a 3.2 m one (2.5 m longer). Both keep beyond the
    inflation radius, so the Nav2 cost is zero along both paths and only the clearance weight tells them
    apart."""
    s = np.full((140, 200), 100, np.int8)
    s[5:135, 5:195] = 0
    s[37:71, 70:130] = 100  # the block: y 1.85 .. 3.55 m, x 3.5 .. 6.5 m
    cm = costmap_from_state(s)
    start, goal = (1.0, 2.7), (9.0, 2.7)
    plain = get_planner("medial-axis", clearance_weight=0.0).plan(cm, start, goal)
    wide = get_planner("medial-axis", clearance_weight=3.0).plan(cm, start, goal)
    assert plain.ok and wide.ok
    assert_valid_path(cm, wide.path_xy_m, start, goal)
    st_plain, st_wide = path_stats(cm, plain.path_xy_m), path_stats(cm, wide.path_xy_m)
    assert st_plain.max_cost == 0 and st_wide.max_cost == 0
    assert plain.path_xy_m[:, 1].min() < 1.85 and wide.path_xy_m[:, 1].max() > 3.55  # narrow vs wide side
    assert st_wide.mean_clearance_m > st_plain.mean_clearance_m + 0.3


@pytest.mark.parametrize("frac", [0.0, 0.9])
def test_clearance_field_from_the_cost_map_or_computed_gives_the_same_path(frac: float) -> None:
    """``Costmap.from_occupancy`` keeps its inflation's distance transform; a cost map built from the bare cost
    array has none, so the planner computes it over the crop. Both must give the same path."""
    cm = costmap_from_state(random_obstacle_map(7, unknown=True), res_m=0.05)
    assert cm.clearance_m is not None
    exact = ndimage.distance_transform_edt(cm.cost != 254) * cm.res_m
    assert np.allclose(cm.clearance_m, exact, atol=1e-6)
    bare = Costmap(cm.cost, cm.res_m, cm.origin_xy_m)
    assert bare.clearance_m is None
    lab = components4(cm)
    cells = np.argwhere(lab == np.bincount(lab.ravel())[1:].argmax() + 1)
    rng = np.random.default_rng(1)
    for _ in range(10):
        a, b = cells[rng.integers(len(cells), size=2)]
        s, g = cm.cell_to_world(*a), cm.cell_to_world(*b)
        r1 = get_planner("medial-axis", shortcut_clearance_frac=frac).plan(cm, s, g)
        r2 = get_planner("medial-axis", shortcut_clearance_frac=frac).plan(bare, s, g)
        assert r1.ok and r2.ok
        assert np.array_equal(r1.path_xy_m, r2.path_xy_m)
    assert bare.clearance_m is None  # the planner's fallback did not need the full-map field


def test_bad_medial_axis_config_is_rejected() -> None:
    for bad in (
        {"endpoint_choice": "farthest"},
        {"line_weight": 0.5},
        {"clearance_weight": -1.0},
        {"shortcut_clearance_frac": 1.5},
        {"clearance_ref_m": 0.0},
    ):
        with pytest.raises(ValueError):
            get_planner("medial-axis", **bad)
