"""The success rule and the metrics, on hand-built cases with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.geometry import Pose2D
from agent.sim import SimConfig, SimEnv
from agent.sim.metrics import bootstrap_interval, check_success, soft_spl, spl, wilson_interval
from agent.sim.occupancy import OccupancyGrid, geodesic_field
from agent.sim.region import success_region
from tests.sim.handmade import two_rooms_with_vases

CFG = SimConfig(width=160, height=120, hfov_deg=79.0)
K = 1


def stop_check(x_m: float, yaw_rad: float, target: int = 100, tilt_rad: float = math.radians(-30)):
    scene = two_rooms_with_vases()
    env = SimEnv(scene, CFG, Pose2D(x_m, 2.0, yaw_rad), start_tilt_rad=tilt_rad)
    f = env.observe()
    return check_success(scene, f.instance_ids, env.x_m, env.y_m, [target], K, 1.0)


def test_stop_at_0_9_m_in_view_succeeds():
    r = stop_check(3.0 - 0.9, 0.0)
    assert r.success and r.distance_m == pytest.approx(0.9) and r.pixels >= K


def test_stop_at_1_1_m_in_view_fails():
    r = stop_check(3.0 - 1.1, 0.0)
    assert not r.success and r.pixels >= K and r.reason == "target too far"


def test_stop_at_0_9_m_facing_away_fails():
    r = stop_check(3.0 - 0.9, math.pi)
    assert not r.success and r.pixels == 0 and r.reason == "target not in view"


def test_stop_at_0_9_m_behind_a_wall_fails():
    # vase 101 is in the other room, 0.9 m from x=5.4, with the shared wall between
    r = stop_check(6.3 - 0.9, 0.0, target=101)
    assert r.distance_m == pytest.approx(0.9)
    assert not r.success and r.pixels == 0


def test_success_region_needs_line_of_sight():
    scene = two_rooms_with_vases()
    env = SimEnv(scene, CFG, Pose2D(1.0, 1.0, 0.0))
    kw = dict(success_distance_m=1.0, camera_height_m=0.9, vfov_deg=63.0, tilt_min_deg=-60, tilt_max_deg=30)
    reg_a = success_region(scene, env.grid, [100], **kw)
    reg_b = success_region(scene, env.grid, [101], **kw)
    assert reg_a.any()
    # room 0 has reachable cells within 1 m of vase 101, but none sees it through the wall
    assert env.grid.is_traversable(5.4, 2.0)
    assert not reg_b.any()


def test_spl_soft_spl_by_hand():
    assert spl(True, 5.0, 10.0) == pytest.approx(0.5)
    assert spl(True, 5.0, 4.0) == pytest.approx(1.0)  # p < l cannot beat 1
    assert spl(False, 5.0, 5.0) == 0.0
    # 3 of 4 metres closed, path twice as long as needed
    assert soft_spl(4.0, 8.0, 1.0) == pytest.approx(0.75 * 0.5)
    assert soft_spl(4.0, 2.0, 6.0) == 0.0  # ended further than it started


def test_dtg_is_geodesic_around_an_obstacle():
    # 1 m x 3 m box of cells with a wall splitting it except at the top: U-turn path
    res = 0.05
    occ = np.zeros((60, 60), bool)
    occ[:50, 28:32] = True  # wall from the bottom, 2.5 m high, gap at the top
    trav = ~occ
    grid = OccupancyGrid(occ, trav, res, (0.0, 0.0), 0.0)
    goal = np.zeros_like(occ)
    goal[0, 45] = True  # bottom right
    f = geodesic_field(grid, goal)
    d = f.at(0.75, 0.025)  # bottom left, straight-line 1.5 m away
    # around the wall: up 2.5 m, over, down 2.5 m => about 5.2 m
    assert 5.0 < d < 5.6


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(0, 10)[0] == pytest.approx(0.0) and wilson_interval(10, 10)[1] == pytest.approx(
        1.0
    )
    assert wilson_interval(10, 10)[0] == pytest.approx(0.7225, abs=1e-4)


def test_bootstrap_interval_brackets_the_mean_and_is_seeded():
    vals = list(np.linspace(0, 1, 50))
    lo, hi = bootstrap_interval(vals)
    assert lo < 0.5 < hi and hi - lo < 0.4
    assert bootstrap_interval(vals) == (lo, hi)


def test_fewer_than_k_target_pixels_is_not_in_view():
    scene = two_rooms_with_vases()
    env = SimEnv(scene, CFG, Pose2D(2.1, 2.0, 0.0), start_tilt_rad=math.radians(-30))
    ids = env.observe().instance_ids
    n = int((ids == 100).sum())
    assert check_success(scene, ids, env.x_m, env.y_m, [100], n, 1.0).success
    r = check_success(scene, ids, env.x_m, env.y_m, [100], n + 1, 1.0)
    assert not r.success and r.reason == "target not in view"
