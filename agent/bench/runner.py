"""Running one episode: build the scene, drive a method, score the outcome. Pure function of its inputs."""

from __future__ import annotations

import logging
import math
import time
import traceback
from dataclasses import dataclass, field

from agent.bench.registry import EpisodeTask, Method, MethodContext, MethodSpec, Privileged
from agent.sim.env import SimConfig, SimEnv
from agent.sim.episodes import Episode, episode_field
from agent.sim.frame import Action, Frame
from agent.sim.metrics import check_success, soft_spl, spl
from agent.sim.occupancy import build_occupancy
from agent.sim.suites import success_min_pixels

log = logging.getLogger(__name__)


@dataclass(slots=True)
class RunOptions:
    """Harness-level settings of a run."""

    width: int | None = None
    """Override the suite's image width (not protocol-conforming; for quick runs)."""
    height: int | None = None
    viz_dir: str | None = None
    """Write a top-down PNG and first-person frames of this episode here."""
    noise: dict[str, float] = field(default_factory=dict)
    """SimConfig noise fields (``move_noise_std_m``, ``turn_noise_std_deg``, ``pose_noise_xy_std_m``,
    ``pose_noise_yaw_std_deg``); the noise is seeded per episode."""


def task_of(ep: Episode, width: int, height: int) -> EpisodeTask:
    return EpisodeTask(
        suite=ep.suite,
        split=ep.split,
        episode_id=ep.episode_id,
        seed=ep.episode_seed,
        target_category=ep.target_category,
        description=ep.description,
        instance_specific=ep.instance_specific,
        max_steps=ep.max_steps,
        success_distance_m=ep.success_distance_m,
        hfov_deg=ep.hfov_deg,
        width=width,
        height=height,
    )


def make_method(spec: MethodSpec, ctx: MethodContext) -> tuple[Method, Privileged | None]:
    priv = Privileged() if spec.privileged else None
    ctx = MethodContext(seed=ctx.seed, options=dict(ctx.options), privileged=priv)
    return spec.factory(ctx), priv


def run_episode(method: Method, priv: Privileged | None, ep: Episode, opts: RunOptions) -> dict:
    """Run ``method`` on ``ep`` and return the JSONL record (status ``ok``); exceptions propagate."""
    t0 = time.perf_counter()
    width, height = opts.width or ep.width, opts.height or ep.height
    scene = ep.build_scene()
    grid = build_occupancy(scene)
    field_ = episode_field(ep, scene, grid)
    cfg = SimConfig(
        width=width, height=height, hfov_deg=ep.hfov_deg, noise_seed=ep.episode_seed, **opts.noise
    )
    env = SimEnv(scene, cfg, ep.start, ep.start_tilt_rad, grid=grid)
    if priv is not None:
        priv.scene, priv.episode, priv.env, priv.goal_field = scene, ep, env, field_
    task = task_of(ep, width, height)
    frame: Frame = env.observe()
    method.reset(task, frame)
    frames = [frame.rgb] if opts.viz_dir else []
    stopped, collisions = False, 0
    check = None
    while env.steps < ep.max_steps:
        action = method.act(frame)
        if not isinstance(action, Action):
            raise TypeError(f"method returned {action!r}, not an Action")
        res = env.step(action)
        frame = res.frame
        collisions += int(res.collided)
        if opts.viz_dir and (env.steps % 10 == 0 or action is Action.STOP):
            frames.append(frame.rgb)
        if action is Action.STOP:
            stopped = True
            break
    k = success_min_pixels(width, height)
    check = check_success(
        scene, frame.instance_ids, env.x_m, env.y_m, ep.target_ids, k, ep.success_distance_m
    )
    success = stopped and check.success
    dtg = field_.at(env.x_m, env.y_m)
    dtg = dtg if math.isfinite(dtg) else ep.geodesic_m
    if success:  # a success is at the goal even where the conservative region stops short of it
        dtg = 0.0
    info = method.info() if hasattr(method, "info") else {}
    rec = {
        "episode_id": ep.episode_id,
        "index": ep.index,
        "status": "ok",
        "suite": ep.suite,
        "split": ep.split,
        "target_category": ep.target_category,
        "description": ep.description,
        "success": bool(success),
        "spl": spl(success, ep.geodesic_m, env.path_length_m),
        "soft_spl": soft_spl(ep.geodesic_m, env.path_length_m, dtg),
        "dtg_m": float(dtg),
        "geodesic_m": float(ep.geodesic_m),
        "path_length_m": float(env.path_length_m),
        "steps": int(env.steps),
        "stopped": stopped,
        "stop_reason": check.reason if stopped else "step budget exhausted",
        "target_pixels": check.pixels,
        "target_distance_m": float(check.distance_m),
        "collisions": collisions,
        "trajectory": [[round(x, 3), round(y, 3), round(a, 3)] for x, y, a in env.trajectory],
        "info": info,
        "elapsed_s": round(time.perf_counter() - t0, 3),
    }
    if opts.viz_dir:
        from agent.bench.viz import write_viz

        write_viz(opts.viz_dir, ep, scene, grid, field_, rec, frames)
    return rec


def error_record(ep_id: str, index: int, exc: BaseException) -> dict:
    return {
        "episode_id": ep_id,
        "index": index,
        "status": "error",
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": "".join(traceback.format_exception(exc)),
    }
