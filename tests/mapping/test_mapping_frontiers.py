"""Frontier extraction on crafted maps, and incremental updates equal to a full recomputation."""

from __future__ import annotations

import math

import numpy as np

from agent.geometry import CameraIntrinsics, CameraPose, Pose2D
from agent.mapping import FrontierConfig, FrontierTracker, MapConfig, SemanticMap
from tests.mapping.synthetic import render_depth


def _room(openings: list[tuple[int, int]]) -> SemanticMap:
    """A 3.2 m map with an explored 40x40-cell room walled in, with gaps (rows) in its east wall."""
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=3.2))
    assert m.shape == (64, 64)
    m.explored[10:50, 10:50] = True
    m.obstacle[10:50, 10] = True
    m.obstacle[10:50, 49] = True
    m.obstacle[10, 10:50] = True
    m.obstacle[49, 10:50] = True
    for a, b in openings:
        m.obstacle[a:b, 49] = False
    m.mark_dirty(np.array([0, 63]), np.array([0, 63]))
    return m


def test_closed_room_has_no_frontier():
    m = _room([])
    assert FrontierTracker(m).update() == []


def test_door_gap_is_one_frontier_at_the_door():
    m = _room([(20, 32)])
    fr = FrontierTracker(m).update()
    assert len(fr) == 1
    f = fr[0]
    assert f.size_cells == 12
    assert set(f.cells_ij[:, 1].tolist()) == {49}
    assert set(f.cells_ij[:, 0].tolist()) == set(range(20, 32))
    x, y = f.goal_xy_m
    assert m.world_to_cell(x, y)[1] == 49
    assert abs(m.world_to_cell(x, y)[0] - 25.5) <= 1


def test_two_doors_two_clusters_and_small_gaps_are_dropped():
    m = _room([(14, 24), (30, 46)])  # 10 and 16 cells
    fr = FrontierTracker(m, FrontierConfig(min_size_cells=8)).update()
    assert sorted(f.size_cells for f in fr) == [10, 16]
    m2 = _room([(14, 24), (30, 33)])
    fr2 = FrontierTracker(m2, FrontierConfig(min_size_cells=8)).update()
    assert [f.size_cells for f in fr2] == [10]  # the 3-cell crack is noise


def test_diagonal_neighbours_join_one_cluster():
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=3.2))
    # a staircase of explored cells: each one touches unknown, and they connect only diagonally
    for k in range(10):
        m.explored[20 + k, 20 + k] = True
    m.mark_dirty(np.array([0, 63]), np.array([0, 63]))
    fr = FrontierTracker(m, FrontierConfig(min_size_cells=5)).update()
    assert len(fr) == 1 and fr[0].size_cells == 10


def test_incremental_updates_match_full_recomputation():
    intr = CameraIntrinsics.from_hfov(320, 240, math.radians(79.0))
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=4.0, pixel_stride=2))
    tracker = FrontierTracker(m)
    rng = np.random.default_rng(3)
    x, y = 0.0, 0.0
    for step in range(30):
        yaw = float(rng.uniform(-math.pi, math.pi))
        x, y = x + float(rng.uniform(-0.3, 0.3)), y + float(rng.uniform(-0.3, 0.3))
        cam = CameraPose(x, y, yaw, 0.9, math.radians(-30.0))
        m.integrate_depth(render_depth(intr, cam, walls_x_m=[-3.0, 3.5], walls_y_m=[-2.5, 4.0]), intr, cam)
        m.mark_visited(Pose2D(x, y, yaw))
        inc = tracker.update()
        fresh = FrontierTracker(m)
        full = fresh.update()
        assert np.array_equal(tracker.mask, fresh.mask), step
        assert sorted(f.size_cells for f in inc) == sorted(f.size_cells for f in full)
    assert m.grid.grow_count >= 1  # the map grew along the way, and the mask grew with it
    # in a closed box fully looked at, the frontier ends up small compared with the explored area
    assert tracker.mask.sum() < 0.2 * m.explored.sum()
