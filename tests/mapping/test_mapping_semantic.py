"""Semantic map geometry: walls, free space, growth, detection placement and the transport layers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.geometry import CameraIntrinsics, CameraPose, Pose2D
from agent.mapping import MapConfig, SemanticMap, to_transport_layers
from agent.mapping.export import CELL_OBSTACLE, CELL_REJECTED, CELL_TARGET, CELL_UNKNOWN, CELL_VISITED
from tests.mapping.synthetic import render_depth

INTR = CameraIntrinsics.from_hfov(640, 480, math.radians(79.0))


def _cells_world(m: SemanticMap, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.nonzero(mask)
    return m.grid.cell_to_world(i, j)


def test_wall_in_front_lands_in_its_cells():
    cam = CameraPose(0.0, 0.0, 0.0, 0.9, math.radians(-30.0))
    depth = render_depth(INTR, cam, walls_x_m=[3.0])
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0))
    m.integrate_depth(depth, INTR, cam)
    xs, ys = _cells_world(m, m.obstacle)
    assert xs.size > 50
    # the wall plane x = 3.0 lies on the boundary between cells centred at 2.975 and 3.025
    assert np.all(np.abs(xs - 3.0) <= 0.03), np.unique(xs)
    # the wall spans the horizontal field of view at 3 m: |y| up to 3 tan(39.5 deg) = 2.47 m
    assert ys.min() < -2.2 and ys.max() > 2.2
    # floor between the robot and the wall is free, beyond it unknown
    free = m.free()
    for x in (1.5, 2.0, 2.8):
        i, j = m.world_to_cell(x, 0.0)
        assert free[i, j], x
    i, j = m.world_to_cell(3.5, 0.0)
    assert not m.explored[i, j]
    assert not m.obstacle[m.world_to_cell(2.5, 0.0)]


def test_wall_to_the_left_with_yaw_and_no_tilt():
    # yaw 90 deg looks along +y; wall y = 2.0
    cam = CameraPose(1.0, -1.0, math.pi / 2, 0.9, 0.0)
    depth = render_depth(INTR, cam, walls_y_m=[2.0])
    m = SemanticMap(Pose2D(1.0, -1.0, math.pi / 2))
    m.integrate_depth(depth, INTR, cam)
    xs, ys = _cells_world(m, m.obstacle)
    assert xs.size > 50
    assert np.all(np.abs(ys - 2.0) <= 0.03)
    # the floor is only visible from 0.9 / tan(31.7 deg) = 1.46 m on; rays still clear the near space
    assert m.free()[m.world_to_cell(1.0, 0.0)]


def test_points_outside_the_height_band_are_not_obstacles():
    cam = CameraPose(0.0, 0.0, 0.0, 0.9, 0.0)
    depth = render_depth(INTR, cam, walls_x_m=[2.0], wall_height_m=2.5)
    cfg = MapConfig(obstacle_max_z_m=1.5)
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), cfg)
    m.integrate_depth(depth, INTR, cam)
    assert m.obstacle.any()
    # a wall that only exists above 1.6 m (a shelf overhang) gives nothing
    m2 = SemanticMap(Pose2D(0.0, 0.0, 0.0), cfg)
    d2 = depth.copy()
    v = np.arange(INTR.height)
    # pixels above the horizon row at 2 m see z > 0.9 + ...: keep only those whose height exceeds 1.6 m
    z = 0.9 - (v + 0.5 - INTR.cy) / INTR.fy * 2.0
    d2[z <= 1.6, :] = 0.0
    m2.integrate_depth(d2, INTR, cam)
    assert not m2.obstacle.any()


def test_map_grows_when_the_robot_leaves_it_and_keeps_cells():
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=4.0))
    cam = CameraPose(0.0, 0.0, 0.0, 0.9, math.radians(-30.0))
    m.integrate_depth(render_depth(INTR, cam, walls_x_m=[1.5]), INTR, cam)
    before = set(zip(*[a.round(3) for a in _cells_world(m, m.obstacle)], strict=True))
    shape0 = m.shape
    m.mark_visited(Pose2D(-7.0, 5.0, 0.0))
    assert m.shape[0] > shape0[0] and m.shape[1] > shape0[1]
    after = set(zip(*[a.round(3) for a in _cells_world(m, m.obstacle)], strict=True))
    assert before == after  # same world positions after the origin moved
    assert m.visited[m.world_to_cell(-7.0, 5.0)]


def test_far_depth_is_ignored():
    cam = CameraPose(0.0, 0.0, 0.0, 0.9, 0.0)
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(max_range_m=5.0))
    m.integrate_depth(render_depth(INTR, cam, walls_x_m=[8.0]), INTR, cam)
    assert not m.obstacle.any()


def test_bad_depth_shape_is_rejected():
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="depth shape"):
        m.integrate_depth(np.zeros((10, 10), np.float32), INTR, CameraPose(0, 0, 0, 0.9, 0))


def test_detection_is_placed_at_the_object_not_the_background():
    cam = CameraPose(0.0, 0.0, 0.0, 0.9, 0.0)
    depth = render_depth(INTR, cam, walls_x_m=[4.0])
    # an object: a 0.4 m wide box face at x = 2.0, y in [0.3, 0.7], z in [0.5, 0.9]
    v, u = np.mgrid[0 : INTR.height, 0 : INTR.width]
    yl = -(u + 0.5 - INTR.cx) / INTR.fx * 2.0
    zl = 0.9 - (v + 0.5 - INTR.cy) / INTR.fy * 2.0
    obj = (yl >= 0.3) & (yl <= 0.7) & (zl >= 0.5) & (zl <= 0.9)
    depth[obj] = 2.0
    uu, vv = u[obj], v[obj]
    # a loose box, as detectors give, with background wall pixels in it
    box = (float(uu.min()) - 15, float(vv.min()) - 15, float(uu.max()) + 15, float(vv.max()) + 10)
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0))
    placed = m.place_detection("Mug", 0.8, box, depth, INTR, cam)
    assert placed.xy_m is not None
    assert placed.xy_m[0] == pytest.approx(2.0, abs=0.05)
    assert placed.xy_m[1] == pytest.approx(0.5, abs=0.08)
    assert placed.range_m == pytest.approx(2.0, abs=0.1)
    layer = m.category_layer("Mug")
    assert layer is not None and float(layer.max()) == pytest.approx(0.8)
    xs, _ = _cells_world(m, layer > 0)
    assert np.all(np.abs(xs - 2.0) < 0.06)  # nothing smeared onto the wall at 4 m
    # a higher score raises the channel, a lower one does not lower it
    m.place_detection("Mug", 0.5, box, depth, INTR, cam, mask=obj)
    assert float(m.category_layer("Mug").max()) == pytest.approx(0.8)
    assert m.categories() == ["Mug"]


def test_rooms_rejections_and_transport_layers():
    cam = CameraPose(0.0, 0.0, 0.0, 0.9, math.radians(-30.0))
    depth = render_depth(INTR, cam, walls_x_m=[3.0])
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0))
    m.integrate_depth(depth, INTR, cam)
    m.mark_visited(Pose2D(0.0, 0.0, 0.0))
    n = m.place_room("Kitchen", 0.7, (0, 0, 320, 480), depth, INTR, cam)
    assert n > 0 and m.rooms() == ["Kitchen"]
    box = (300.0, 300.0, 340.0, 340.0)
    m.place_detection("Mug", 0.9, box, depth, INTR, cam)
    lay = to_transport_layers(m, "Mug")
    assert lay.cells.dtype == np.uint8 and lay.cells.shape == m.shape
    assert (lay.cells == CELL_TARGET).any()
    assert (lay.cells == CELL_OBSTACLE).any() and (lay.cells == CELL_VISITED).any()
    assert (lay.cells == CELL_UNKNOWN).any()
    assert lay.room_labels == ["Kitchen"] and (lay.room == 1).any()
    # the kitchen was seen on the left half of the image only (map +y side)
    _, ys = _cells_world(m, lay.room == 1)
    assert np.median(ys) > 0.0
    rej = m.place_rejection(0.9, box, depth, INTR, cam)
    assert rej.xy_m is not None and m.is_rejected(*rej.xy_m)
    lay2 = to_transport_layers(m, "Mug")
    assert not (lay2.cells == CELL_TARGET).any()  # the vetoed proposal no longer shows as the target
    assert (lay2.cells == CELL_REJECTED).any()
