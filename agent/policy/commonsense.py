"""ESC's commonsense frontier policy, and the nearest-frontier baseline (FBE / CoW).

Per frontier f and target t the grounded soft rules are (bodies in [0, 1]):

- object co-occurrence, for each detected category o != t with a prior:
  ``CoOcc(o, t) & Near(o, f) -> Choose(f)`` with body ``prior(o, t) * e_o(f)``, and the negative rule
  ``!CoOcc(o, t) & Near(o, f) -> !Choose(f)`` with body ``(1 - prior(o, t)) * e_o(f)``, where ``e_o(f)`` is
  the highest detection confidence of o mapped within ``object_radius_m`` (1.6 m) of the frontier;
- room co-occurrence, the same with room types and ``room_radius_m`` (0.6 m);
- distance: ``ShortDist(f) -> Choose(f)`` with body ``s_d = 1 - (clip(d, 0, 11.6) - 1.6) / 10``; frontiers
  nearer than ``min_distance_m`` (1.6 m) are dropped (unless that would drop all of them);
- the prior ``!Choose(f)``.

The bodies use the product of prior and evidence, as ESC does; the rules are then scored with Łukasiewicz
implication and squared hinges, and solved in closed form (``agent.policy.psl``). A frontier without semantic
evidence is ranked by distance alone, so with uniform priors ESC reduces to a nearest-frontier search.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from agent.mapping import SemanticMap
from agent.policy.base import PolicyInput, ScoredFrontier, register_policy
from agent.policy.geodesic import GeodesicField
from agent.policy.knowledge import TargetPriors, norm_name
from agent.policy.priors import PriorProvider
from agent.policy.psl import GroundRules, solve

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class EscWeights:
    """PSL rule weights and ranges. Defaults chosen so that strong semantic evidence outweighs a few metres."""

    object: float = 2.0
    """CoOcc(o, t) & Near(o, f) -> Choose(f)."""
    object_negative: float = 0.5
    """!CoOcc(o, t) & Near(o, f) -> !Choose(f)."""
    room: float = 1.0
    """CoOcc(r, t) & In(r, f) -> Choose(f)."""
    room_negative: float = 0.5
    """!CoOcc(r, t) & In(r, f) -> !Choose(f)."""
    distance: float = 1.0
    """ShortDist(f) -> Choose(f)."""
    prior: float = 1.0
    """!Choose(f): keeps a frontier without evidence below one with it."""
    object_radius_m: float = 1.6
    room_radius_m: float = 0.6
    min_distance_m: float = 1.6
    """Frontiers nearer than this are dropped (ESC): they are usually the robot's own blind spot."""
    max_samples: int = 24
    """Frontier cells sampled per cluster for the evidence search."""
    room_pool: int = 4
    """Room channels are max-pooled by this factor before the radius search (dense layers)."""


def distance_score(d_m: float, min_distance_m: float = 1.6) -> float:
    """ESC's s_d = 1 - (clip(d, 0, 10 + min) - min) / 10."""
    return 1.0 - (min(max(d_m, 0.0), 10.0 + min_distance_m) - min_distance_m) / 10.0


def _samples(m: SemanticMap, cells_ij: np.ndarray, n: int) -> np.ndarray:
    idx = np.linspace(0, cells_ij.shape[0] - 1, min(n, cells_ij.shape[0])).round().astype(int)
    xs, ys = m.grid.cell_to_world(cells_ij[idx, 0], cells_ij[idx, 1])
    return np.stack([xs, ys], axis=1)


def near_max(
    sample_xy: np.ndarray,
    owner: np.ndarray,
    n_owners: int,
    cells_xy: np.ndarray,
    vals: np.ndarray,
    radius_m: float,
) -> np.ndarray:
    """Per owner (frontier), the max of ``vals`` over cells within ``radius_m`` of any of its sample points."""
    out = np.zeros(n_owners)
    if cells_xy.shape[0] == 0 or sample_xy.shape[0] == 0:
        return out
    r2 = radius_m * radius_m
    chunk = max(1, 2_000_000 // max(1, cells_xy.shape[0]))
    for a in range(0, sample_xy.shape[0], chunk):
        s = sample_xy[a : a + chunk]
        d2 = ((s[:, None, :] - cells_xy[None, :, :]) ** 2).sum(axis=2)
        best = np.where(d2 <= r2, vals[None, :], 0.0).max(axis=1)
        np.maximum.at(out, owner[a : a + chunk], best)
    return out


def _layer_cells(m: SemanticMap, arr: np.ndarray, pool: int) -> tuple[np.ndarray, np.ndarray]:
    if pool > 1:
        h, w = arr.shape
        hp, wp = h // pool, w // pool
        pooled = arr[: hp * pool, : wp * pool].reshape(hp, pool, wp, pool).max(axis=(1, 3))
        ii, jj = np.nonzero(pooled > 0.0)
        xs = m.origin_xy_m[0] + (jj + 0.5) * pool * m.res_m
        ys = m.origin_xy_m[1] + (ii + 0.5) * pool * m.res_m
        return np.stack([xs, ys], axis=1), pooled[ii, jj].astype(np.float64)
    ii, jj = np.nonzero(arr > 0.0)
    xs, ys = m.grid.cell_to_world(ii, jj)
    return np.stack([xs, ys], axis=1), arr[ii, jj].astype(np.float64)


def frontier_distances(inp: PolicyInput, field: GeodesicField | None) -> np.ndarray:
    """Geodesic distance to the nearest reachable cell of each frontier (Euclidean to its goal if none is)."""
    rx, ry = inp.robot_xy_m
    out = np.full(len(inp.frontiers), math.inf)
    if field is not None:
        f = field.coarsen
        h, w = field.field.shape
        for k, fr in enumerate(inp.frontiers):
            ci = np.clip(fr.cells_ij[:, 0] // f, 0, h - 1)
            cj = np.clip(fr.cells_ij[:, 1] // f, 0, w - 1)
            out[k] = float(field.field[ci, cj].min())
    if not np.isfinite(out).any():
        out = np.array([math.hypot(f.goal_xy_m[0] - rx, f.goal_xy_m[1] - ry) for f in inp.frontiers])
    return out


def usable(inp: PolicyInput, dist: np.ndarray, min_distance_m: float) -> np.ndarray:
    keep = np.isfinite(dist)
    for ex, ey in inp.excluded_xy_m:
        for k, f in enumerate(inp.frontiers):
            if math.hypot(f.goal_xy_m[0] - ex, f.goal_xy_m[1] - ey) <= inp.exclude_radius_m:
                keep[k] = False
    far = keep & (dist >= min_distance_m)
    return far if far.any() else keep


@register_policy("esc")
class EscPolicy:
    """ESC: PSL over object, room and distance rules."""

    name = "esc"
    switch_margin = 0.1
    """Score by which a new frontier must beat the current one before the robot changes its mind."""

    def __init__(self, priors: PriorProvider | None = None, weights: EscWeights | None = None):
        self.priors = priors or PriorProvider()
        self.weights = weights or EscWeights()

    def ground(
        self, target: TargetPriors, obj_e: dict[str, float], room_e: dict[str, float], d_m: float
    ) -> GroundRules:
        """The grounded rules of one frontier from its evidence (category -> confidence) and distance."""
        w = self.weights
        g = GroundRules()
        for o, e in obj_e.items():
            p = target.obj(o)
            if p is None or e <= 0.0:
                continue
            g.positive(w.object, p * e)
            g.negative(w.object_negative, (1.0 - p) * e)
        for r, e in room_e.items():
            p = target.room(r)
            if p is None or e <= 0.0:
                continue
            g.positive(w.room, p * e)
            g.negative(w.room_negative, (1.0 - p) * e)
        g.positive(w.distance, distance_score(d_m, w.min_distance_m))
        return g

    def rank(self, inp: PolicyInput) -> list[ScoredFrontier]:
        if not inp.frontiers:
            return []
        w = self.weights
        m = inp.map
        tp = self.priors.get(inp.target)
        field = GeodesicField(m, inp.robot_xy_m)
        dist = frontier_distances(inp, field)
        keep = usable(inp, dist, w.min_distance_m)
        idx = [k for k in range(len(inp.frontiers)) if keep[k]]
        if not idx:
            return []
        samples, owner = [], []
        for n, k in enumerate(idx):
            s = _samples(m, inp.frontiers[k].cells_ij, w.max_samples)
            samples.append(s)
            owner.append(np.full(s.shape[0], n))
        sxy, own = np.concatenate(samples), np.concatenate(owner)
        tkey = norm_name(inp.target)
        obj_ev: dict[str, np.ndarray] = {}
        if tp.objects:
            for o in m.categories():
                if norm_name(o) == tkey or tp.obj(o) is None:
                    continue
                cells, vals = _layer_cells(m, m.category_layer(o), 1)  # type: ignore[arg-type]
                obj_ev[o] = near_max(sxy, own, len(idx), cells, vals, w.object_radius_m)
        room_ev: dict[str, np.ndarray] = {}
        if tp.rooms:
            for r in m.rooms():
                if tp.room(r) is None:
                    continue
                cells, vals = _layer_cells(m, m.room_layer(r), w.room_pool)  # type: ignore[arg-type]
                # pooling moves cell centres by up to half a pooled cell: widen the radius to match
                room_ev[r] = near_max(
                    sxy, own, len(idx), cells, vals, w.room_radius_m + 0.5 * w.room_pool * m.res_m
                )
        out = []
        for n, k in enumerate(idx):
            oe = {o: float(v[n]) for o, v in obj_ev.items()}
            re_ = {r: float(v[n]) for r, v in room_ev.items()}
            rules = self.ground(tp, oe, re_, float(dist[k]))
            y = solve(rules, w.prior)
            terms = {
                "object": max(oe.values(), default=0.0),
                "room": max(re_.values(), default=0.0),
                "distance": distance_score(float(dist[k]), w.min_distance_m),
            }
            out.append(ScoredFrontier(inp.frontiers[k], y, float(dist[k]), terms))
        out.sort(key=lambda s: (-s.score, s.distance_m))
        return out


@register_policy("nearest")
class NearestFrontierPolicy:
    """Frontier-based exploration (Yamauchi; CoW's FBE): the geodesically nearest usable frontier."""

    name = "nearest"
    switch_margin = 1.0
    """Metres by which a new frontier must be nearer before the robot changes its mind."""

    def __init__(self, min_distance_m: float = 0.5):
        self.min_distance_m = min_distance_m

    def rank(self, inp: PolicyInput) -> list[ScoredFrontier]:
        if not inp.frontiers:
            return []
        dist = frontier_distances(inp, GeodesicField(inp.map, inp.robot_xy_m))
        keep = usable(inp, dist, self.min_distance_m)
        out = [
            ScoredFrontier(f, -float(dist[k]), float(dist[k]), {"distance": float(dist[k])})
            for k, f in enumerate(inp.frontiers)
            if keep[k]
        ]
        out.sort(key=lambda s: -s.score)
        return out
