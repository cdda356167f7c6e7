"""SimEnv: actions, collisions in sub-steps, tilt limits, noise, what a frame carries."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.geometry import Pose2D
from agent.sim import Action, SimConfig, SimEnv
from tests.sim.handmade import two_rooms_with_vases

SMALL = SimConfig(width=64, height=48)


def env_at(x, y, yaw=0.0, cfg=SMALL) -> SimEnv:
    return SimEnv(two_rooms_with_vases(), cfg, Pose2D(x, y, yaw))


def test_move_ahead_is_0_25_m_and_turns_are_30_degrees():
    env = env_at(1.0, 1.0, 0.0)
    r = env.step(Action.MOVE_AHEAD)
    assert r.moved and not r.collided and r.distance_m == pytest.approx(0.25)
    assert (env.x_m, env.y_m) == pytest.approx((1.25, 1.0))
    env.step(Action.ROTATE_LEFT)
    assert env.yaw_rad == pytest.approx(math.radians(30))
    env.step(Action.ROTATE_RIGHT)
    env.step(Action.ROTATE_RIGHT)
    assert env.yaw_rad == pytest.approx(math.radians(-30))
    assert env.path_length_m == pytest.approx(0.25)


def test_blocked_move_leaves_pose_unchanged_and_reports_failure():
    # 0.35 m from the west wall face (x=0.05): a 0.25 m move would bring the centre within the 0.18 m radius
    env = env_at(0.4, 2.0, math.pi)
    before = env.true_pose
    r = env.step(Action.MOVE_AHEAD)
    assert not r.moved and r.collided and r.distance_m == 0.0
    assert env.true_pose == before
    assert env.path_length_m == 0.0


def test_collision_is_checked_along_the_move_not_only_at_its_end():
    # a long step would land past the vase (x 3.00-3.14); the sub-steps hit it on the way
    cfg = SimConfig(width=32, height=24, move_step_m=1.2)
    env = env_at(2.5, 2.0, 0.0, cfg)
    assert env.grid.is_traversable(3.7, 2.0)
    r = env.step(Action.MOVE_AHEAD)
    assert not r.moved and env.x_m == pytest.approx(2.5)


def test_move_into_a_wall_between_rooms_is_blocked():
    env = env_at(5.6, 2.0, 0.0)
    for _ in range(3):
        env.step(Action.MOVE_AHEAD)
    assert env.x_m < 5.83  # never reaches the wall at 6.0 minus the radius


def test_start_in_an_obstacle_is_refused():
    with pytest.raises(ValueError, match="not traversable"):
        env_at(3.07, 2.0)


def test_tilt_steps_and_limits():
    env = env_at(1.0, 1.0)
    assert env.step(Action.LOOK_UP).moved
    assert env.tilt_rad == pytest.approx(math.radians(30))
    assert not env.step(Action.LOOK_UP).moved  # max 30 up
    for _ in range(3):
        assert env.step(Action.LOOK_DOWN).moved
    assert env.tilt_rad == pytest.approx(math.radians(-60))
    assert not env.step(Action.LOOK_DOWN).moved
    assert env.observe().camera.tilt_rad == pytest.approx(math.radians(-60))


def test_frame_contents_and_visible_only_lists_instances_with_pixels():
    env = env_at(2.0, 2.0, 0.0)
    f = env.observe()
    assert f.rgb.shape == (48, 64, 3) and f.depth_m.shape == (48, 64) and f.instance_ids.shape == (48, 64)
    present = set(np.unique(f.instance_ids)) - {-1}
    assert set(f.visible) == present
    assert 100 in f.visible and f.visible[100].category == "Vase"
    assert 101 not in f.visible  # behind the wall
    walls = [m for m in f.visible.values() if m.category == "Wall"]
    assert walls and all(m.structural and m.room_type == "LivingRoom" for m in walls)
    f2 = env.step(Action.ROTATE_LEFT).frame
    assert f2.step == 1 and f2.stamp_ns > f.stamp_ns


def test_stop_ends_the_episode():
    env = env_at(1.0, 1.0)
    assert env.step(Action.STOP).done
    with pytest.raises(RuntimeError):
        env.step(Action.MOVE_AHEAD)


def test_pose_noise_perturbs_the_sensor_not_the_truth():
    cfg = SimConfig(width=32, height=24, pose_noise_xy_std_m=0.05, pose_noise_yaw_std_deg=2.0, noise_seed=3)
    env = env_at(1.0, 1.0, 0.0, cfg)
    env.step(Action.MOVE_AHEAD)
    f = env.observe()
    assert (env.x_m, env.y_m) == pytest.approx((1.25, 1.0))
    assert (f.pose.x_m, f.pose.y_m) != pytest.approx((1.25, 1.0), abs=1e-6)
    assert f.camera.x_m == f.pose.x_m


def test_actuation_noise_is_seeded():
    cfg = SimConfig(width=32, height=24, move_noise_std_m=0.02, turn_noise_std_deg=3.0, noise_seed=9)
    a, b = env_at(1.0, 1.0, 0.0, cfg), env_at(1.0, 1.0, 0.0, cfg)
    for env in (a, b):
        for act in (Action.MOVE_AHEAD, Action.ROTATE_LEFT, Action.MOVE_AHEAD):
            env.step(act)
    assert a.true_pose == b.true_pose
    assert a.x_m != pytest.approx(1.0 + 0.25 + 0.25 * math.cos(math.radians(30)), abs=1e-6)


def test_random_start_is_traversable_and_seeded():
    from agent.sim import generate_scene, random_start

    scene = generate_scene(2)
    a, b = random_start(scene, seed=4), random_start(scene, seed=4)
    assert a == b
    env = SimEnv(scene, SMALL, a)
    assert env.grid.is_traversable(a.x_m, a.y_m)


def test_frame_stamps_follow_the_simulated_clock():
    cfg = SimConfig(width=16, height=12, step_dt_s=0.5, start_stamp_ns=1_000_000_000)
    env = env_at(1.0, 1.0, 0.0, cfg)
    assert env.observe().stamp_ns == 1_000_000_000
    assert env.step(Action.ROTATE_LEFT).frame.stamp_ns == 1_500_000_000
