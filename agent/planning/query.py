"""Input checks and per-map data shared by every planner.

``prepare`` turns (cost map, start, goal, tolerance) into grid coordinates and the set of goal cells the path
may end in, or into the failing :class:`PlanResult` (out of map, start lethal, goal lethal, other
component)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from agent.planning.costmap import NO_INFORMATION, Costmap
from agent.planning.grid_ops import endpoint_cell, fill_component, label_components
from agent.planning.result import PlanResult, PlanStatus


@dataclass(frozen=True)
class MapData:
    """Per-map-version facts: the traversable set and its 4-connected components."""

    trav: np.ndarray
    """bool (H, W): cells a path may enter."""
    labels: np.ndarray
    """int32 (H, W): 4-connected component id, 0 where not traversable. With ``lazy`` only the components
    asked for so far (:meth:`component_at`) carry their id; every other cell reads 0."""
    known_trav: np.ndarray
    """bool (H, W): traversable and known; smoothing shortcuts stay inside it so they never cut into unknown."""
    _boxes: dict[int, tuple[slice, slice]] = field(default_factory=dict)
    lazy: bool = False
    """Components are flood-filled on first use instead of labelling the whole map up front: a cold query
    then pays for the start's component only (see :func:`grid_ops.fill_component`)."""

    def component_at(self, cell: tuple[int, int]) -> int:
        """Component id of ``cell`` (0 when it is not traversable); fills it first if ``lazy``."""
        lab = int(self.labels[cell])
        if lab or not self.lazy or not self.trav[cell]:
            return lab
        box, mask = fill_component(self.trav, cell)
        lab = len(self._boxes) + 1  # lazy boxes are only ever stored here, one per filled component
        np.copyto(self.labels[box], lab, where=mask)
        self._boxes[lab] = box
        return lab

    def box(self, component: int) -> tuple[slice, slice]:
        """Bounding box of one component (computed on first use: maps have many tiny components)."""
        b = self._boxes.get(component)
        if b is None:
            m = self.labels == component
            rows = np.flatnonzero(m.any(axis=1))
            cols = np.flatnonzero(m[rows[0] : rows[-1] + 1].any(axis=0))
            b = (slice(int(rows[0]), int(rows[-1]) + 1), slice(int(cols[0]), int(cols[-1]) + 1))
            self._boxes[component] = b
        return b


def build_map_data(
    costmap: Costmap, allow_unknown: bool, lethal_cost: int = 254, lazy: bool = False
) -> MapData:
    """The traversable set and its components; ``lazy`` leaves the labelling to :meth:`MapData.component_at`
    (same components, numbered in the order they are asked for)."""
    trav = costmap.traversable(allow_unknown, lethal_cost)
    labels = np.zeros(trav.shape, dtype=np.int32) if lazy else label_components(trav)
    known = trav & (costmap.cost != NO_INFORMATION) if allow_unknown else trav
    return MapData(trav=trav, labels=labels, known_trav=known, lazy=lazy)


@dataclass(frozen=True)
class Query:
    start_uv: np.ndarray
    """Start in continuous grid units (u along columns, v along rows)."""
    goal_uv: np.ndarray
    start_cell: tuple[int, int]
    goal_cell: tuple[int, int]
    component: int
    goal_cells: np.ndarray
    """(K, 2) [i, j]: traversable cells of the start's component the path may end in (goal cell first)."""
    exact_goal: bool
    """True when the goal cell itself is a goal cell, so the path ends exactly at the goal point."""


def elapsed_ms(t0: float) -> float:
    return (time.perf_counter() - t0) * 1e3


def _check_xy(name: str, xy: tuple[float, float]) -> tuple[float, float]:
    try:
        x, y = float(xy[0]), float(xy[1])
    except (TypeError, ValueError, IndexError):
        raise ValueError(f"{name} must be (x_m, y_m), got {xy!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be finite, got {xy!r}")
    return x, y


def prepare(
    costmap: Costmap,
    md: MapData,
    start_xy_m: tuple[float, float],
    goal_xy_m: tuple[float, float],
    goal_tolerance_m: float,
    planner: str,
    t0: float,
) -> Query | PlanResult:
    """Validate a query; a :class:`PlanResult` means it fails before any search."""
    sx, sy = _check_xy("start_xy_m", start_xy_m)
    gx, gy = _check_xy("goal_xy_m", goal_xy_m)
    if not (math.isfinite(goal_tolerance_m) and goal_tolerance_m >= 0):
        raise ValueError(f"goal_tolerance_m must be a finite number >= 0, got {goal_tolerance_m!r}")
    start_uv, goal_uv = costmap.world_to_grid(np.array([[sx, sy], [gx, gy]]))
    sc = endpoint_cell(costmap.shape, start_uv)
    gc = endpoint_cell(costmap.shape, goal_uv)
    if sc is None or gc is None:
        which = "start" if sc is None else "goal"
        xy = (sx, sy) if sc is None else (gx, gy)
        h, w = costmap.shape
        x0, y0 = costmap.origin_xy_m
        bounds = f"x {x0:.2f}..{x0 + w * costmap.res_m:.2f}, y {y0:.2f}..{y0 + h * costmap.res_m:.2f}"
        return PlanResult.failure(
            PlanStatus.OUT_OF_MAP,
            f"{which} ({xy[0]:.2f}, {xy[1]:.2f}) is outside the map ({bounds})",
            elapsed_ms(t0),
            planner,
        )
    if not md.trav[sc]:
        return PlanResult.failure(
            PlanStatus.START_LETHAL,
            f"start ({sx:.2f}, {sy:.2f}) is in a non-traversable cell (cost {int(costmap.cost[sc])})",
            elapsed_ms(t0),
            planner,
        )
    comp = md.component_at(sc)
    tol_cells = goal_tolerance_m / costmap.res_m
    r = int(math.ceil(tol_cells))
    gi, gj = gc
    i0, i1 = max(0, gi - r), min(costmap.shape[0], gi + r + 1)
    j0, j1 = max(0, gj - r), min(costmap.shape[1], gj + r + 1)
    ii, jj = np.mgrid[i0:i1, j0:j1]
    # cell centres within the tolerance of the goal point (the goal's own cell always counts)
    d = np.hypot(jj + 0.5 - goal_uv[0], ii + 0.5 - goal_uv[1])
    near = (d <= tol_cells + 1e-9) | ((ii == gi) & (jj == gj))
    lab = md.labels[i0:i1, j0:j1]
    ok = near & (lab == comp)
    if not ok.any():
        if md.trav[gc] or (near & md.trav[i0:i1, j0:j1]).any():
            return PlanResult.failure(
                PlanStatus.OTHER_COMPONENT,
                f"goal ({gx:.2f}, {gy:.2f}) is not connected to the start's component",
                elapsed_ms(t0),
                planner,
            )
        return PlanResult.failure(
            PlanStatus.GOAL_LETHAL,
            f"goal ({gx:.2f}, {gy:.2f}) is in a non-traversable cell (cost {int(costmap.cost[gc])})"
            + (f" with no traversable cell within {goal_tolerance_m:.2f} m" if goal_tolerance_m > 0 else ""),
            elapsed_ms(t0),
            planner,
        )
    order = np.argsort(d[ok], kind="stable")
    cells = np.column_stack([ii[ok], jj[ok]])[order]
    exact = bool(md.labels[gc] == comp)
    return Query(start_uv, goal_uv, sc, gc, comp, cells, exact)
