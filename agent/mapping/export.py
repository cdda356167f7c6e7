"""Views of the semantic map for other areas: a planning cost map and the transport's uint8 layers.

The planning area's ``Costmap.from_occupancy`` does the Nav2 inflation; this module only says which cells are
free, occupied or unknown. Unknown cells stay unknown (cost 255), which the planners may cross at a high cost
so that paths can lead into unexplored space.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import binary_dilation

from agent.mapping.semantic_map import SemanticMap

if TYPE_CHECKING:
    from agent.planning import Costmap, OccupancyMap

# transport.messages.MapCell values (kept as plain ints so mapping does not import transport)
CELL_UNKNOWN, CELL_FREE, CELL_OBSTACLE, CELL_VISITED, CELL_REJECTED, CELL_TARGET = 0, 1, 2, 3, 4, 5


@dataclass(frozen=True, slots=True)
class CostmapConfig:
    robot_radius_m: float = 0.18
    """The simulated robot's radius (the sim collides against a 0.18 m inflation)."""
    inflation_radius_m: float = 0.5
    cost_scaling_factor: float = 3.0
    lethal_radius_m: float = 0.0
    """Also mark cells within this distance of an obstacle lethal. Planners that ignore graded costs (FMM)
    then keep the robot's centre this far from obstacles; 0 leaves the obstacles as they are."""
    clear_radius_m: float = 0.15
    """Around ``clear_xy_m`` (the robot), cells made lethal only by ``lethal_radius_m`` are freed again, so a
    robot standing near a wall can still plan away from it."""


def occupancy_state(
    m: SemanticMap,
    lethal_radius_m: float = 0.0,
    clear_xy_m: tuple[float, float] | None = None,
    clear_radius_m: float = 0.15,
) -> np.ndarray:
    """ROS OccupancyGrid values: -1 unknown, 0 free, 100 occupied (int8, the map's shape)."""
    state = np.full(m.shape, -1, dtype=np.int8)
    state[m.explored | m.visited] = 0
    occ = m.obstacle
    if lethal_radius_m > 0.0 and occ.any():
        ii, jj = np.nonzero(occ)
        k = int(np.ceil(lethal_radius_m / m.res_m))
        i0, i1 = max(0, int(ii.min()) - k), min(m.shape[0], int(ii.max()) + k + 1)
        j0, j1 = max(0, int(jj.min()) - k), min(m.shape[1], int(jj.max()) + k + 1)
        yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
        grown = np.zeros(m.shape, dtype=bool)
        grown[i0:i1, j0:j1] = binary_dilation(occ[i0:i1, j0:j1], structure=(yy * yy + xx * xx) <= k * k)
        if clear_xy_m is not None:
            ci, cj = m.world_to_cell(*clear_xy_m)
            r = int(np.ceil(clear_radius_m / m.res_m))
            sl = (slice(max(0, ci - r), ci + r + 1), slice(max(0, cj - r), cj + r + 1))
            grown[sl] &= occ[sl]
        occ = grown
    state[occ] = 100
    return state


def to_occupancy(
    m: SemanticMap, lethal_radius_m: float = 0.0, clear_xy_m: tuple[float, float] | None = None
) -> OccupancyMap:
    from agent.planning import OccupancyMap

    return OccupancyMap(
        state=occupancy_state(m, lethal_radius_m, clear_xy_m), res_m=m.res_m, origin_xy_m=m.origin_xy_m
    )


def to_costmap(
    m: SemanticMap,
    config: CostmapConfig | None = None,
    version: int | None = None,
    clear_xy_m: tuple[float, float] | None = None,
) -> Costmap:
    """Obstacles lethal with Nav2 inflation, unknown left unknown.

    ``version`` keys the planners' caches: pass a number that changes whenever the costs may have changed
    (None draws a fresh process-unique one).
    """
    from agent.planning import Costmap, OccupancyMap

    c = config or CostmapConfig()
    return Costmap.from_occupancy(
        OccupancyMap(
            state=occupancy_state(m, c.lethal_radius_m, clear_xy_m, c.clear_radius_m),
            res_m=m.res_m,
            origin_xy_m=m.origin_xy_m,
        ),
        robot_radius_m=c.robot_radius_m,
        inflation_radius_m=c.inflation_radius_m,
        cost_scaling_factor=c.cost_scaling_factor,
        version=version if version is not None else -1,
    )


@dataclass(frozen=True, slots=True)
class TransportLayers:
    """The map as the transport's map stream carries it."""

    cells: np.ndarray
    """uint8 MapCell codes: 0 unknown, 1 free, 2 obstacle, 3 visited, 4 rejected, 5 target."""
    room: np.ndarray
    """uint8: 0 none, k = room_labels[k - 1]."""
    room_labels: list[str]
    res_m: float
    origin_xy_m: tuple[float, float]


def to_transport_layers(
    m: SemanticMap,
    target_label: str | None = None,
    *,
    target_min_score: float = 0.3,
    room_min_score: float = 0.2,
) -> TransportLayers:
    cells = np.zeros(m.shape, dtype=np.uint8)
    cells[m.explored | m.visited] = CELL_FREE
    cells[m.obstacle] = CELL_OBSTACLE
    cells[m.visited] = CELL_VISITED
    cells[m.rejected > 0.0] = CELL_REJECTED
    if target_label is not None:
        t = m.category_layer(target_label)
        if t is not None:
            cells[(t >= target_min_score) & (m.rejected <= 0.0)] = CELL_TARGET
    labels = m.rooms()
    room = np.zeros(m.shape, dtype=np.uint8)
    if labels:
        stack = np.stack([m.room_layer(r) for r in labels])  # type: ignore[misc]
        best = np.argmax(stack, axis=0)
        val = np.take_along_axis(stack, best[None], axis=0)[0]
        room = np.where(val >= room_min_score, best + 1, 0).astype(np.uint8)
    return TransportLayers(cells, room, labels, m.res_m, m.origin_xy_m)
