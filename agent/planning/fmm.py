"""Fast Marching planner (the simulation planner of ESC / SemExp).

scikit-fmm computes the geodesic distance from the goal cells over the traversable set (edge-adjacent
propagation, hence 4-connected reachability). Unknown cells are slowed to ``unknown_speed`` so paths enter
unexplored space only when it saves a lot. The path is extracted by neighbour stepping: every cell points to
the 8-neighbour (no corner cutting) with the steepest drop of the field, a pointer chase from the start
follows it to the goal, and a line-of-sight pass pulls the staircase straight. Every reachable cell has an
edge neighbour with a strictly smaller value (the eikonal update uses only smaller upwind neighbours), so
stepping cannot stall the way plain gradient descent does in one-cell passages.

The field and its pointers are cached per (map version, goal cells), so an exploring agent that replans toward
the same frontier from a new pose pays only the pointer chase."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.ma as ma
import skfmm

from agent.planning.cache import VersionCache
from agent.planning.costmap import NO_INFORMATION, Costmap
from agent.planning.grid_ops import pull_known
from agent.planning.query import MapData, Query, build_map_data, elapsed_ms, prepare
from agent.planning.result import PlanResult, PlanStatus

_STEPS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass(frozen=True)
class FMMConfig:
    allow_unknown: bool = True
    """Let paths enter unknown (255) cells."""
    lethal_cost: int = 254
    """Known cells at or above this cost are blocked: 254 = only lethal (the default, every non-lethal cell is
    traversable), 253 = also the inscribed zone, where a circular robot's footprint touches an obstacle."""
    unknown_speed: float = 0.25
    """Relative speed in unknown cells (1 = as cheap as free space)."""
    smooth: bool = True
    """Pull the neighbour-stepping staircase straight with line-of-sight checks."""
    cache_size: int = 8
    """Distance fields kept (one per map version and goal)."""


@dataclass(frozen=True)
class GoalField:
    """Travel time from the goal cells over one component's bounding box (crop coordinates)."""

    box: tuple[slice, slice]
    dist_m: np.ndarray
    """float64 crop: geodesic (time-weighted) distance to the goal cells, metres; inf where unreachable."""
    next_flat: np.ndarray
    """int64 crop.size: flat index of the next cell toward the goal, -1 at goal cells and unreachable ones."""


def _goal_field(md: MapData, costmap: Costmap, q: Query, cfg: FMMConfig) -> GoalField:
    box = md.box(q.component)
    comp = md.labels[box] == q.component
    h, w = comp.shape
    phi = np.ones((h, w), dtype=np.float64)
    gi = q.goal_cells[:, 0] - box[0].start
    gj = q.goal_cells[:, 1] - box[1].start
    phi[gi, gj] = 0.0
    phi_ma = ma.masked_array(phi, mask=~comp)
    unknown = comp & (costmap.cost[box] == NO_INFORMATION)
    if unknown.any() and cfg.unknown_speed != 1.0:
        speed = np.where(unknown, cfg.unknown_speed, 1.0)
        d = skfmm.travel_time(phi_ma, speed, dx=costmap.res_m)
    else:
        d = skfmm.distance(phi_ma, dx=costmap.res_m)
    dist = np.asarray(ma.filled(d, np.inf), dtype=np.float64)
    dist[~comp] = np.inf
    dist[gi, gj] = 0.0

    # steepest-drop pointer per cell, diagonals only where an edge neighbour is traversable
    pad = np.full((h + 2, w + 2), np.inf)
    pad[1:-1, 1:-1] = dist
    tpad = np.zeros((h + 2, w + 2), dtype=bool)
    tpad[1:-1, 1:-1] = comp
    best = np.zeros((h, w))
    best_k = np.full((h, w), -1, dtype=np.int64)
    for k, (di, dj) in enumerate(_STEPS):
        nb = pad[1 + di : 1 + di + h, 1 + dj : 1 + dj + w]
        with np.errstate(invalid="ignore"):  # inf - inf where both cells are unreachable
            drop = (dist - nb) / math.hypot(di, dj)
        if di and dj:
            corner_ok = tpad[1 + di : 1 + di + h, 1 : 1 + w] | tpad[1 : 1 + h, 1 + dj : 1 + dj + w]
            drop = np.where(corner_ok, drop, -np.inf)
        drop = np.where(np.isfinite(nb), drop, -np.inf)
        better = drop > best
        best = np.where(better, drop, best)
        best_k[better] = k
    ii, jj = np.mgrid[0:h, 0:w]
    di_arr = np.array([s[0] for s in _STEPS] + [0])
    dj_arr = np.array([s[1] for s in _STEPS] + [0])
    ni = ii + di_arr[best_k]
    nj = jj + dj_arr[best_k]
    nxt = np.where(best_k >= 0, ni * w + nj, -1).ravel()
    nxt[(gi * w + gj)] = -1
    return GoalField(box=box, dist_m=dist, next_flat=nxt.astype(np.int64))


class FMMPlanner:
    """Geodesic planner: scikit-fmm distance from the goal, neighbour stepping from the start."""

    name = "fmm"

    def __init__(self, **config: object) -> None:
        self.config = FMMConfig(**config)  # type: ignore[arg-type]
        if not (0.0 < self.config.unknown_speed <= 1.0):
            raise ValueError(f"unknown_speed must be in (0, 1], got {self.config.unknown_speed}")
        self._maps: VersionCache[MapData] = VersionCache(2)
        self._fields: VersionCache[GoalField] = VersionCache(self.config.cache_size)

    def goal_field(self, costmap: Costmap, q: Query) -> tuple[GoalField, bool]:
        md, _ = self._maps.get_or_build(costmap, None, lambda: self._build_md(costmap))
        key = (q.component, q.goal_cells.tobytes())
        return self._fields.get_or_build(costmap, key, lambda: _goal_field(md, costmap, q, self.config))

    def _build_md(self, costmap: Costmap) -> MapData:
        return build_map_data(costmap, self.config.allow_unknown, self.config.lethal_cost)

    def plan(
        self,
        costmap: Costmap,
        start_xy_m: tuple[float, float],
        goal_xy_m: tuple[float, float],
        goal_tolerance_m: float = 0.0,
    ) -> PlanResult:
        t0 = time.perf_counter()
        md, cold_map = self._maps.get_or_build(costmap, None, lambda: self._build_md(costmap))
        q = prepare(costmap, md, start_xy_m, goal_xy_m, goal_tolerance_m, self.name, t0)
        if isinstance(q, PlanResult):
            return q
        field, cold = self.goal_field(costmap, q)
        box = field.box
        h, w = field.dist_m.shape
        si, sj = q.start_cell[0] - box[0].start, q.start_cell[1] - box[1].start
        if not math.isfinite(field.dist_m[si, sj]):
            return PlanResult.failure(
                PlanStatus.UNREACHABLE,
                "the distance field did not reach the start",
                elapsed_ms(t0),
                self.name,
            )
        # pointer chase toward the goal; the field strictly decreases, so it ends within the component size
        chain = [si * w + sj]
        nxt = field.next_flat
        cur = chain[0]
        limit = h * w
        while nxt[cur] >= 0 and len(chain) <= limit:
            cur = int(nxt[cur])
            chain.append(cur)
        ci, cj = np.divmod(np.asarray(chain, dtype=np.int64), w)
        if field.dist_m[ci[-1], cj[-1]] != 0.0:
            return PlanResult.failure(
                PlanStatus.UNREACHABLE,
                "neighbour stepping stalled before the goal",
                elapsed_ms(t0),
                self.name,
            )
        cells_uv = np.column_stack([cj + box[1].start + 0.5, ci + box[0].start + 0.5])
        # exact start and goal points are joined to their own cells' centres: a diagonal step taken from a
        # point off the centre could clip a blocked corner cell
        pts = [q.start_uv[None, :], cells_uv]
        if q.exact_goal and (ci[-1] + box[0].start, cj[-1] + box[1].start) == q.goal_cell:
            pts.append(q.goal_uv[None, :])
        uv = np.concatenate(pts, axis=0)
        if self.config.smooth:
            uv = pull_known(md.known_trav, costmap.cost, uv)
        path = uv * costmap.res_m + np.asarray(costmap.origin_xy_m)
        start_i = q.start_cell
        geo = float(field.dist_m[start_i[0] - box[0].start, start_i[1] - box[1].start])
        return PlanResult.success(
            path,
            elapsed_ms(t0),
            self.name,
            cold=bool(cold or cold_map),
            geodesic_m=geo,
            chain_cells=len(chain),
        )
