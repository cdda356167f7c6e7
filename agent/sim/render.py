"""Numba ray caster for scenes of axis-aligned boxes: RGB, depth along the optical axis, instance ids.

Each box is projected to the screen once per frame; its pixel rectangle and its nearest depth (the minimum of
the optical-axis depth over its corners, exact for a box) let every row keep only the boxes that can cover it,
sorted near to far. A pixel stops testing boxes once the next box's nearest depth is beyond its current hit, so
the room around the camera culls everything behind its walls. Rays are ``d = R_map_optical @ [x, y, 1]``, so
the slab parameter ``t`` of a hit IS its depth along the optical axis.

Runs single-threaded (``numba.njit(cache=True)``, no ``parallel``): on this shared 2-core machine two numba
threads were unstable under load, and the benchmark harness parallelises over processes instead.
"""

from __future__ import annotations

import numba
import numpy as np

from agent.geometry import CameraIntrinsics, CameraPose

NEAR_M = 0.01
"""Near clipping depth, metres."""

# fixed texture tables (global constants are frozen into the compiled code)
NOISE = (np.random.default_rng(12345).random((64, 64)) - 0.5).astype(np.float64)
STRIPE = (0.5 * np.sin(np.arange(64) * (2.0 * np.pi * 3.0 / 64.0))).astype(np.float64)


@numba.njit(cache=True)
def _project_boxes(lo, hi, R, t, fx, fy, cx, cy, W, H, near):
    """Per box: pixel rectangle of the part in front of the near plane, and nearest depth; ``valid`` False
    when the box is behind the camera or off screen."""
    n = lo.shape[0]
    u0 = np.empty(n, np.int32)
    u1 = np.empty(n, np.int32)
    v0 = np.empty(n, np.int32)
    v1 = np.empty(n, np.int32)
    zmin = np.empty(n, np.float64)
    valid = np.zeros(n, np.bool_)
    pc = np.empty((8, 3), np.float64)
    for k in range(n):
        zlo = 1e30
        zhi = -1e30
        for c in range(8):
            px = (lo[k, 0] if (c & 1) == 0 else hi[k, 0]) - t[0]
            py = (lo[k, 1] if (c & 2) == 0 else hi[k, 1]) - t[1]
            pz = (lo[k, 2] if (c & 4) == 0 else hi[k, 2]) - t[2]
            # camera frame = R^T p
            pc[c, 0] = R[0, 0] * px + R[1, 0] * py + R[2, 0] * pz
            pc[c, 1] = R[0, 1] * px + R[1, 1] * py + R[2, 1] * pz
            pc[c, 2] = R[0, 2] * px + R[1, 2] * py + R[2, 2] * pz
            zlo = min(zlo, pc[c, 2])
            zhi = max(zhi, pc[c, 2])
        zmin[k] = max(zlo, 0.0)
        if zhi <= near:
            continue
        umin = 1e30
        umax = -1e30
        vmin = 1e30
        vmax = -1e30
        for c in range(8):
            if pc[c, 2] > near:
                uu = fx * pc[c, 0] / pc[c, 2] + cx
                vv = fy * pc[c, 1] / pc[c, 2] + cy
                umin = min(umin, uu)
                umax = max(umax, uu)
                vmin = min(vmin, vv)
                vmax = max(vmax, vv)
        if zlo <= near:
            # clip the 12 edges (corner pairs differing in one bit) at the near plane
            for a in range(8):
                for bit in (1, 2, 4):
                    b = a | bit
                    if b == a:
                        continue
                    za = pc[a, 2]
                    zb = pc[b, 2]
                    if (za > near) != (zb > near):
                        s = (near - za) / (zb - za)
                        xq = pc[a, 0] + s * (pc[b, 0] - pc[a, 0])
                        yq = pc[a, 1] + s * (pc[b, 1] - pc[a, 1])
                        uu = fx * xq / near + cx
                        vv = fy * yq / near + cy
                        umin = min(umin, uu)
                        umax = max(umax, uu)
                        vmin = min(vmin, vv)
                        vmax = max(vmax, vv)
        umin = max(min(umin, 1e9), -1e9)
        umax = max(min(umax, 1e9), -1e9)
        vmin = max(min(vmin, 1e9), -1e9)
        vmax = max(min(vmax, 1e9), -1e9)
        a0 = int(np.floor(umin - 0.5))
        b0 = int(np.ceil(umax + 0.5))
        c0 = int(np.floor(vmin - 0.5))
        d0 = int(np.ceil(vmax + 0.5))
        if b0 < 0 or a0 > W - 1 or d0 < 0 or c0 > H - 1:
            continue
        u0[k], u1[k] = max(a0, 0), min(b0, W - 1)
        v0[k], v1[k] = max(c0, 0), min(d0, H - 1)
        valid[k] = True
    return u0, u1, v0, v1, zmin, valid


@numba.njit(cache=True)
def _render(lo, hi, inst, color, tex, noise, R, t, fx, fy, cx, cy, W, H, near, rgb, depth, ids):
    u0, u1, v0, v1, zmin, valid = _project_boxes(lo, hi, R, t, fx, fy, cx, cy, W, H, near)
    order = np.argsort(zmin)
    n = lo.shape[0]
    cand = np.empty(n, np.int64)
    for v in range(H):
        m = 0
        for q in range(n):
            k = order[q]
            if valid[k] and v0[k] <= v and v <= v1[k]:
                cand[m] = k
                m += 1
        yv = (v + 0.5 - cy) / fy
        for u in range(W):
            xu = (u + 0.5 - cx) / fx
            dx = R[0, 0] * xu + R[0, 1] * yv + R[0, 2]
            dy = R[1, 0] * xu + R[1, 1] * yv + R[1, 2]
            dz = R[2, 0] * xu + R[2, 1] * yv + R[2, 2]
            ix = 1.0 / dx if dx != 0.0 else 1e30
            iy = 1.0 / dy if dy != 0.0 else 1e30
            iz = 1.0 / dz if dz != 0.0 else 1e30
            best = 1e30
            bk = -1
            baxis = 0
            for q in range(m):
                k = cand[q]
                if zmin[k] >= best:
                    break
                if u < u0[k] or u > u1[k]:
                    continue
                ta = (lo[k, 0] - t[0]) * ix
                tb = (hi[k, 0] - t[0]) * ix
                tmin = min(ta, tb)
                tmax = max(ta, tb)
                axis = 0
                ta = (lo[k, 1] - t[1]) * iy
                tb = (hi[k, 1] - t[1]) * iy
                s0 = min(ta, tb)
                s1 = max(ta, tb)
                if s0 > tmin:
                    tmin = s0
                    axis = 1
                tmax = min(tmax, s1)
                ta = (lo[k, 2] - t[2]) * iz
                tb = (hi[k, 2] - t[2]) * iz
                s0 = min(ta, tb)
                s1 = max(ta, tb)
                if s0 > tmin:
                    tmin = s0
                    axis = 2
                tmax = min(tmax, s1)
                if tmax >= tmin and tmin > near and tmin < best:
                    best = tmin
                    bk = k
                    baxis = axis
            if bk < 0:
                depth[v, u] = 0.0
                ids[v, u] = -1
                rgb[v, u, 0] = 0
                rgb[v, u, 1] = 0
                rgb[v, u, 2] = 0
                continue
            depth[v, u] = best
            ids[v, u] = inst[bk]
            px = t[0] + best * dx
            py = t[1] + best * dy
            pz = t[2] + best * dz
            if baxis == 0:
                f = 0.84 if dx < 0.0 else 0.7
            elif baxis == 1:
                f = 0.77 if dy < 0.0 else 0.62
            else:
                f = 1.0 if dz < 0.0 else 0.55
            f = f / (1.0 + 0.03 * best)
            kind = tex[bk]
            g = 0.0
            if kind != 0:
                # table lookups instead of hashing: texture is most of the per-pixel cost otherwise
                jx = np.int64(px * 50.0)
                jy = np.int64(py * 50.0)
                jz = np.int64(pz * 50.0)
                if kind == 1:
                    g = NOISE[(jx + 7 * jz + 31 * bk) & 63, (jy + 13 * jz) & 63]
                elif kind == 2:
                    g = (
                        0.6 * STRIPE[(jx + jy + (jz >> 3)) & 63]
                        + 0.4 * NOISE[(jx >> 1) & 63, (jz * 3 + bk) & 63]
                    )
                elif kind == 3:
                    g = NOISE[((jx >> 2) + 5 * (jz >> 2) + 17 * bk) & 63, ((jy >> 2) + 11 * (jz >> 2)) & 63]
                else:
                    tile = ((jx // 25) + (jy // 25)) & 1
                    g = 0.35 * (tile - 0.5) + 0.65 * NOISE[jx & 63, (jy >> 2) & 63]
            amp = noise[bk]
            f = f * (1.0 + 2.0 * amp * g)
            for c in range(3):
                val = color[bk, c] * f * 255.0
                rgb[v, u, c] = np.uint8(min(max(val, 0.0), 255.0))


def render(
    arrays: dict[str, np.ndarray], camera: CameraPose, intr: CameraIntrinsics
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rgb uint8 (H, W, 3), depth_m float32 (H, W), instance_ids int32 (H, W)) of ``arrays`` (see
    :meth:`agent.sim.world.Scene.render_arrays`) seen from ``camera``."""
    H, W = intr.height, intr.width
    rgb = np.empty((H, W, 3), np.uint8)
    depth = np.empty((H, W), np.float32)
    ids = np.empty((H, W), np.int32)
    R = np.ascontiguousarray(camera.R_map_optical(), dtype=np.float64)
    t = np.ascontiguousarray(camera.t_map_optical(), dtype=np.float64)
    _render(
        arrays["lo"],
        arrays["hi"],
        arrays["inst"],
        arrays["color"],
        arrays["tex"],
        arrays["noise"],
        R,
        t,
        float(intr.fx),
        float(intr.fy),
        float(intr.cx),
        float(intr.cy),
        W,
        H,
        NEAR_M,
        rgb,
        depth,
        ids,
    )
    return rgb, depth, ids


@numba.njit(cache=True)
def _segment_blocked(lo, hi, inst, p0, p1, ignore):
    """True when the segment p0 -> p1 (exclusive of its ends) passes through a box not of instance ``ignore``."""
    d0 = p1[0] - p0[0]
    d1 = p1[1] - p0[1]
    d2 = p1[2] - p0[2]
    for k in range(lo.shape[0]):
        if inst[k] == ignore:
            continue
        tmin = 1e-6
        tmax = 1.0 - 1e-6
        hit = True
        for a in range(3):
            d = d0 if a == 0 else (d1 if a == 1 else d2)
            o = p0[a]
            if abs(d) < 1e-12:
                if o < lo[k, a] or o > hi[k, a]:
                    hit = False
                    break
            else:
                ta = (lo[k, a] - o) / d
                tb = (hi[k, a] - o) / d
                if ta > tb:
                    ta, tb = tb, ta
                tmin = max(tmin, ta)
                tmax = min(tmax, tb)
                if tmin > tmax:
                    hit = False
                    break
        if hit:
            return True
    return False


@numba.njit(cache=True)
def visible_from(lo, hi, inst, eyes, targets, ignore):
    """bool per eye (E, 3): whether any target point (T, 3) is in unobstructed line of sight."""
    out = np.zeros(eyes.shape[0], np.bool_)
    for e in range(eyes.shape[0]):
        for q in range(targets.shape[0]):
            if not _segment_blocked(lo, hi, inst, eyes[e], targets[q], ignore):
                out[e] = True
                break
    return out
