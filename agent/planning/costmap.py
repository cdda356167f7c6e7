"""Nav2-style cost maps: static layer from an occupancy map plus Nav2's inflation layer.

Cost values are Nav2's: 0 free, 1..252 inflated, 253 inscribed (the robot's footprint would touch an
obstacle), 254 lethal, 255 unknown. Inflation matches ``nav2_costmap_2d::InflationLayer`` for a circular
robot: a cell at distance d (metres, between cell centres) from the nearest lethal cell costs 253 when
``d <= r_inscribed``, else ``floor(252 * exp(-k * (d - r_inscribed)))`` while ``d`` is within the inflation
radius (``ceil(r_inflation / res)`` cells, as Nav2 rounds it); unknown cells become 253 only inside the
inscribed radius (``inflate_unknown: false``) and stay 255 elsewhere.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from agent.planning.map_io import OCCUPIED, UNKNOWN, OccupancyMap

FREE_SPACE = 0
INSCRIBED = 253
LETHAL = 254
NO_INFORMATION = 255

_versions = itertools.count(1)


def next_version() -> int:
    """A process-unique cost-map version number (used when the caller gives none)."""
    return next(_versions)


def inflation_cost(
    distance_m: np.ndarray | float, robot_radius_m: float, cost_scaling_factor: float
) -> np.ndarray:
    """Nav2's inflation cost for a distance to the nearest lethal cell (0 means on it): uint8."""
    d = np.asarray(distance_m, dtype=np.float64)
    factor = np.exp(-cost_scaling_factor * (d - robot_radius_m))
    cost = np.floor((INSCRIBED - 1) * factor)  # Nav2 casts to unsigned char: truncation
    cost = np.where(d <= robot_radius_m, INSCRIBED, cost)
    cost = np.where(d <= 0.0, LETHAL, cost)
    return np.clip(cost, 0, LETHAL).astype(np.uint8)


def inflate(
    lethal: np.ndarray,
    res_m: float,
    robot_radius_m: float = 0.22,
    inflation_radius_m: float = 0.7,
    cost_scaling_factor: float = 3.0,
) -> np.ndarray:
    """Inflation costs (uint8, H x W) around the ``lethal`` cells; 0 beyond the inflation radius."""
    return inflate_with_distance(lethal, res_m, robot_radius_m, inflation_radius_m, cost_scaling_factor)[0]


def lethal_distance_m(lethal: np.ndarray, res_m: float) -> np.ndarray:
    """float32 (H, W): metres between each cell centre and the nearest lethal cell centre (inf if none)."""
    lethal = np.asarray(lethal, dtype=bool)
    if not lethal.any():
        return np.full(lethal.shape, np.inf, dtype=np.float32)
    return (ndimage.distance_transform_edt(~lethal) * res_m).astype(np.float32)


def inflate_with_distance(
    lethal: np.ndarray,
    res_m: float,
    robot_radius_m: float = 0.22,
    inflation_radius_m: float = 0.7,
    cost_scaling_factor: float = 3.0,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`inflate` plus the distance transform it is computed from (see :func:`lethal_distance_m`)."""
    lethal = np.asarray(lethal, dtype=bool)
    if not lethal.any():
        return np.zeros(lethal.shape, dtype=np.uint8), lethal_distance_m(lethal, res_m)
    # distance between cell centres to the nearest lethal cell, metres (float64 for the costs, as before)
    d64 = ndimage.distance_transform_edt(~lethal) * res_m
    dist_m = d64.astype(np.float32)
    cell_radius = max(0, math.ceil(inflation_radius_m / res_m - 1e-9))
    cost = inflation_cost(d64, robot_radius_m, cost_scaling_factor)
    cost[d64 > cell_radius * res_m + 1e-9] = FREE_SPACE
    return cost, dist_m


@dataclass(frozen=True, eq=False)
class Costmap:
    """A 2-D cost map in the map frame. ``cost`` uint8 (H, W), row i along +y, column j along +x.

    The array is copied and made read-only, so a planner's cache keyed on ``version`` cannot go stale through
    in-place edits. Give every changed map a new ``version`` (``with_cost`` does this); when omitted, a
    process-unique version is drawn.

    ``clearance_m`` (optional, float32 H x W) is the distance from each cell centre to the nearest lethal cell
    centre, metres. ``from_occupancy`` keeps the distance transform its inflation is computed from, so the
    medial-axis planner's clearance-aware weights cost nothing extra; otherwise (and after ``with_cost``) it
    is None and :meth:`lethal_clearance_m` computes it from the lethal cells on first use."""

    cost: np.ndarray
    res_m: float
    origin_xy_m: tuple[float, float]
    version: int = -1
    clearance_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        c = np.asarray(self.cost)
        if c.ndim != 2 or c.size == 0:
            raise ValueError(f"Costmap.cost must be a non-empty 2-D array, got shape {c.shape}")
        if c.dtype != np.uint8:
            if c.min() < 0 or c.max() > 255:
                raise ValueError("Costmap.cost values must lie in 0..255")
        c = np.array(c, dtype=np.uint8, copy=True, order="C")
        c.flags.writeable = False
        if not (math.isfinite(self.res_m) and self.res_m > 0):
            raise ValueError(f"Costmap.res_m must be a positive number, got {self.res_m!r}")
        object.__setattr__(self, "cost", c)
        object.__setattr__(self, "res_m", float(self.res_m))
        object.__setattr__(self, "origin_xy_m", (float(self.origin_xy_m[0]), float(self.origin_xy_m[1])))
        if self.version < 0:
            object.__setattr__(self, "version", next_version())
        if self.clearance_m is not None:
            d = np.array(self.clearance_m, dtype=np.float32, copy=True, order="C")
            if d.shape != c.shape:
                raise ValueError(f"Costmap.clearance_m shape {d.shape} != cost shape {c.shape}")
            d.flags.writeable = False
            object.__setattr__(self, "clearance_m", d)

    def lethal_clearance_m(self) -> np.ndarray:
        """``clearance_m``, computed from the lethal (254) cells and kept when the map did not carry it."""
        if self.clearance_m is None:
            d = lethal_distance_m(self.cost == LETHAL, self.res_m)
            d.flags.writeable = False
            object.__setattr__(self, "clearance_m", d)
        return self.clearance_m  # type: ignore[return-value]

    @classmethod
    def from_occupancy(
        cls,
        occ: OccupancyMap,
        robot_radius_m: float = 0.22,
        inflation_radius_m: float = 0.7,
        cost_scaling_factor: float = 3.0,
        lethal_threshold: int = OCCUPIED,
        version: int = -1,
    ) -> Costmap:
        """Static layer (``state >= lethal_threshold`` lethal, -1 unknown, else free) plus inflation."""
        if robot_radius_m < 0 or inflation_radius_m < 0 or cost_scaling_factor < 0:
            raise ValueError("robot_radius_m, inflation_radius_m and cost_scaling_factor must be >= 0")
        if abs(occ.origin_yaw_rad) > 1e-9:
            raise ValueError(f"rotated map origins are not supported (origin yaw {occ.origin_yaw_rad} rad)")
        st = occ.state
        lethal = st >= lethal_threshold
        unknown = st == UNKNOWN
        infl, dist_m = inflate_with_distance(
            lethal, occ.res_m, robot_radius_m, inflation_radius_m, cost_scaling_factor
        )
        cost = infl.copy()
        # unknown cells keep NO_INFORMATION unless the robot's footprint would already touch an obstacle
        cost[unknown & (infl < INSCRIBED)] = NO_INFORMATION
        cost[lethal] = LETHAL
        return cls(
            cost=cost, res_m=occ.res_m, origin_xy_m=occ.origin_xy_m, version=version, clearance_m=dist_m
        )

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.cost.shape[0]), int(self.cost.shape[1]))

    def with_cost(self, cost: np.ndarray) -> Costmap:
        """A copy with new costs and a fresh version (same geometry)."""
        return Costmap(cost=cost, res_m=self.res_m, origin_xy_m=self.origin_xy_m)

    def world_to_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """Cell (i, j) containing the map-frame point; may lie outside the grid (see ``in_bounds``)."""
        j = math.floor((x_m - self.origin_xy_m[0]) / self.res_m)
        i = math.floor((y_m - self.origin_xy_m[1]) / self.res_m)
        return (i, j)

    def cell_to_world(self, i: int, j: int) -> tuple[float, float]:
        """Map-frame centre of cell (i, j), metres."""
        return (self.origin_xy_m[0] + (j + 0.5) * self.res_m, self.origin_xy_m[1] + (i + 0.5) * self.res_m)

    def world_to_grid(self, xy_m: np.ndarray) -> np.ndarray:
        """Continuous grid coordinates (u along columns, v along rows) of map-frame points (N, 2)."""
        p = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
        return (p - np.asarray(self.origin_xy_m)) / self.res_m

    def cells_to_world(self, ij: np.ndarray) -> np.ndarray:
        """Map-frame centres (N, 2) of cells given as (N, 2) [i, j] rows."""
        ij = np.asarray(ij, dtype=np.float64).reshape(-1, 2)
        return np.column_stack(
            [
                self.origin_xy_m[0] + (ij[:, 1] + 0.5) * self.res_m,
                self.origin_xy_m[1] + (ij[:, 0] + 0.5) * self.res_m,
            ]
        )

    def in_bounds(self, i: int, j: int) -> bool:
        return 0 <= i < self.cost.shape[0] and 0 <= j < self.cost.shape[1]

    def traversable(self, allow_unknown: bool = True, lethal_cost: int = LETHAL) -> np.ndarray:
        """Cells a planner may enter: known cells cheaper than ``lethal_cost`` (254: every non-lethal cell;
        253: also keep out of the inscribed zone, as Nav2's NavFn does), plus unknown if ``allow_unknown``."""
        if not 1 <= lethal_cost <= LETHAL:
            raise ValueError(f"lethal_cost must be in 1..254, got {lethal_cost}")
        c = self.cost
        t = c < lethal_cost
        if allow_unknown:
            t |= c == NO_INFORMATION
        return t
