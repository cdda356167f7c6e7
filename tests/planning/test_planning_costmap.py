"""Cost maps: Nav2 inflation values, unknown handling, world/cell conversion, read-only versions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.planning import INSCRIBED, LETHAL, NO_INFORMATION, Costmap, OccupancyMap


def nav2_cost(d_m: float, res_m: float, r_insc: float, r_infl: float, k: float) -> int:
    """Nav2 InflationLayer::computeCost for a circular robot, written out independently."""
    if d_m == 0.0:
        return 254
    if d_m <= r_insc:
        return 253
    if d_m > math.ceil(r_infl / res_m - 1e-9) * res_m + 1e-9:
        return 0
    return int((253 - 1) * math.exp(-k * (d_m - r_insc)))


@pytest.mark.parametrize(("r_insc", "r_infl", "k"), [(0.22, 0.7, 3.0), (0.3, 1.0, 5.0), (0.1, 0.35, 1.0)])
def test_inflation_matches_nav2_formula(r_insc: float, r_infl: float, k: float) -> None:
    res = 0.05
    state = np.zeros((61, 61), np.int8)
    state[30, 30] = 100
    cm = Costmap.from_occupancy(OccupancyMap(state, res, (0.0, 0.0)), r_insc, r_infl, k)
    ii, jj = np.mgrid[0:61, 0:61]
    for i, j in zip(ii.ravel(), jj.ravel(), strict=True):
        d = math.hypot(i - 30, j - 30) * res
        assert cm.cost[i, j] == nav2_cost(d, res, r_insc, r_infl, k), (i, j, d)


def test_known_inflation_values() -> None:
    # hand-computed with the defaults: 252 * exp(-3 * (0.25 - 0.22)) = 230.3; at 0.70 m: 59.7; 0.75 m is out
    state = np.zeros((1, 40), np.int8)
    state[0, 0] = 100
    cm = Costmap.from_occupancy(OccupancyMap(state, 0.05, (0.0, 0.0)))
    assert cm.cost[0, 0] == LETHAL
    assert cm.cost[0, 4] == INSCRIBED  # 0.20 m
    assert cm.cost[0, 5] == 230  # 0.25 m
    assert cm.cost[0, 14] == 59  # 0.70 m
    assert cm.cost[0, 15] == 0  # 0.75 m, beyond the inflation radius


def test_unknown_cells_become_inscribed_only_near_obstacles() -> None:
    state = np.full((1, 30), -1, np.int8)
    state[0, 0] = 100
    cm = Costmap.from_occupancy(OccupancyMap(state, 0.05, (0.0, 0.0)))
    assert cm.cost[0, 0] == LETHAL
    assert (cm.cost[0, 1:5] == INSCRIBED).all()  # within 0.22 m
    assert (cm.cost[0, 5:] == NO_INFORMATION).all()


def test_no_obstacles_means_free() -> None:
    cm = Costmap.from_occupancy(OccupancyMap(np.zeros((5, 5), np.int8), 0.1, (0.0, 0.0)))
    assert (cm.cost == 0).all()


def test_world_cell_conversion_follows_ros_grid() -> None:
    cm = Costmap(np.zeros((10, 20), np.uint8), 0.5, (-3.0, 2.0), version=7)
    assert cm.cell_to_world(0, 0) == (-2.75, 2.25)
    assert cm.cell_to_world(9, 19) == (-3.0 + 19.5 * 0.5, 2.0 + 9.5 * 0.5)
    for i, j in [(0, 0), (3, 17), (9, 19)]:
        assert cm.world_to_cell(*cm.cell_to_world(i, j)) == (i, j)
    assert cm.world_to_cell(-3.01, 2.0) == (0, -1) and not cm.in_bounds(0, -1)
    assert cm.world_to_cell(-2.5, 2.49) == (0, 1)  # row i grows with y, column j with x


def test_costmap_copies_and_freezes_its_array() -> None:
    arr = np.zeros((4, 4), np.uint8)
    cm = Costmap(arr, 0.1, (0.0, 0.0))
    arr[0, 0] = 254
    assert cm.cost[0, 0] == 0
    with pytest.raises(ValueError):
        cm.cost[0, 0] = 1
    other = cm.with_cost(arr)
    assert other.version != cm.version and other.cost[0, 0] == 254


def test_bad_costmap_input() -> None:
    with pytest.raises(ValueError, match="2-D"):
        Costmap(np.zeros(4, np.uint8), 0.1, (0.0, 0.0))
    with pytest.raises(ValueError, match="res_m"):
        Costmap(np.zeros((2, 2), np.uint8), 0.0, (0.0, 0.0))
    with pytest.raises(ValueError, match="rotated"):
        Costmap.from_occupancy(OccupancyMap(np.zeros((2, 2), np.int8), 0.1, (0.0, 0.0), origin_yaw_rad=0.5))


def test_costmap_keeps_the_inflation_distance_transform_as_clearance() -> None:
    """``from_occupancy`` keeps the metres-to-nearest-lethal field its inflation used (read-only); a cost map
    from a bare array or ``with_cost`` has none until ``lethal_clearance_m()`` computes the same field."""
    state = np.zeros((30, 40), np.int8)
    state[10, 12] = 100
    state[25:, 30:] = 100
    state[0:3, 0:3] = -1
    cm = Costmap.from_occupancy(OccupancyMap(state, 0.05, (0.0, 0.0)))
    assert cm.clearance_m is not None and cm.clearance_m.dtype == np.float32
    assert not cm.clearance_m.flags.writeable
    ii, jj = np.mgrid[0:30, 0:40]
    lethal = np.argwhere(cm.cost == LETHAL)
    d = np.min(np.hypot(ii[..., None] - lethal[:, 0], jj[..., None] - lethal[:, 1]), axis=-1) * 0.05
    assert np.allclose(cm.clearance_m, d, atol=1e-6)
    for bare in (Costmap(cm.cost, cm.res_m, cm.origin_xy_m), cm.with_cost(cm.cost)):
        assert bare.clearance_m is None
        assert np.allclose(bare.lethal_clearance_m(), d, atol=1e-6)
        assert bare.clearance_m is not None  # kept after the first call
    with pytest.raises(ValueError, match="clearance_m shape"):
        Costmap(cm.cost, cm.res_m, cm.origin_xy_m, clearance_m=np.zeros((2, 2)))
