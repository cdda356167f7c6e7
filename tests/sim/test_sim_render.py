"""Renderer: agreement with a brute-force ray caster, depth semantics, ids, colours."""

from __future__ import annotations

import math

import numpy as np

from agent.geometry import CameraIntrinsics, CameraPose
from agent.sim import generate_scene
from agent.sim.render import render
from tests.sim.handmade import two_rooms_with_vases


def brute_force(arr, cam: CameraPose, intr: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Reference: every pixel's ray against every box with numpy, nearest hit wins."""
    R, t = cam.R_map_optical(), cam.t_map_optical()
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    rays = np.stack(
        [(u + 0.5 - intr.cx) / intr.fx, (v + 0.5 - intr.cy) / intr.fy, np.ones_like(u, float)], -1
    )
    d = rays.reshape(-1, 3) @ R.T  # (P, 3) map-frame directions with unit optical-z
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (arr["lo"][None, :, :] - t) * inv[:, None, :]
        t1 = (arr["hi"][None, :, :] - t) * inv[:, None, :]
    tmin = np.nanmax(np.minimum(t0, t1), axis=2)
    tmax = np.nanmin(np.maximum(t0, t1), axis=2)
    hit = (tmax >= tmin) & (tmin > 0.01)
    tt = np.where(hit, tmin, np.inf)
    k = np.argmin(tt, axis=1)
    best = tt[np.arange(tt.shape[0]), k]
    ids = np.where(np.isfinite(best), arr["inst"][k], -1).reshape(intr.height, intr.width)
    depth = np.where(np.isfinite(best), best, 0.0).reshape(intr.height, intr.width)
    return depth, ids


def test_matches_brute_force_on_a_generated_scene():
    scene = generate_scene(5)
    arr = scene.render_arrays()
    intr = CameraIntrinsics.from_hfov(96, 72, math.radians(79))
    agree_total = n_total = 0
    for room in scene.rooms[:3]:
        for yaw, tilt in ((0.3, -0.5), (2.0, 0.0), (4.0, 0.5)):
            cam = CameraPose((room.x0 + room.x1) / 2, (room.y0 + room.y1) / 2, yaw, 0.9, tilt)
            rgb, depth, ids = render(arr, cam, intr)
            ref_depth, ref_ids = brute_force(arr, cam, intr)
            same = ids == ref_ids
            agree_total += int(same.sum())
            n_total += same.size
            np.testing.assert_allclose(depth[same], ref_depth[same], atol=1e-4)
    assert agree_total / n_total >= 0.995


def test_depth_is_along_the_optical_axis_and_ids_name_the_wall():
    scene = two_rooms_with_vases()
    intr = CameraIntrinsics.from_hfov(64, 48, math.radians(60))
    # facing -x from x=1.05: the west wall's inner face is at x=0.05, so 1.0 m ahead everywhere on it
    cam = CameraPose(1.05, 1.0, math.pi, 1.2, 0.0)
    rgb, depth, ids = render(scene.render_arrays(), cam, intr)
    wall_id = next(i.id for i in scene.instances if i.category == "Wall" and i.room_id == 0)
    centre = ids[18:30, 20:44]
    assert (centre == wall_id).all()
    np.testing.assert_allclose(depth[18:30, 20:44], 1.0, atol=1e-5)
    assert rgb.dtype == np.uint8 and depth.dtype == np.float32 and ids.dtype == np.int32


def test_nothing_hit_gives_zero_depth_and_minus_one():
    scene = two_rooms_with_vases()
    intr = CameraIntrinsics.from_hfov(32, 24, math.radians(60))
    cam = CameraPose(-5.0, 2.0, math.pi, 1.0, 0.0)  # outside, looking away from the building
    rgb, depth, ids = render(scene.render_arrays(), cam, intr)
    assert (ids == -1).all() and (depth == 0).all() and (rgb == 0).all()


def test_attribute_colour_shows_in_rgb():
    scene = two_rooms_with_vases()
    intr = CameraIntrinsics.from_hfov(80, 60, math.radians(79))
    cam = CameraPose(2.0, 2.0, 0.0, 0.9, -0.5)
    rgb, depth, ids = render(scene.render_arrays(), cam, intr)
    vase = rgb[ids == 100].astype(float)
    assert vase.shape[0] > 50
    r, g, b = vase.mean(axis=0)
    assert r > 1.8 * g and r > 1.8 * b  # a red vase looks red


def test_camera_inside_a_box_sees_the_next_surface_not_itself():
    scene = two_rooms_with_vases()
    intr = CameraIntrinsics.from_hfov(32, 24, math.radians(60))
    cam = CameraPose(3.07, 2.0, 0.0, 0.15, 0.0)  # inside vase 100
    _, depth, ids = render(scene.render_arrays(), cam, intr)
    assert not (ids == 100).any()
    assert (depth > 0).all()
