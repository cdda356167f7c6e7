"""Global planning on Nav2-style cost maps: map I/O, cost maps, FMM, medial-axis and grid planners.

Geometry only: nothing here imports perception, policy or the simulator."""

from agent.planning.costmap import (
    FREE_SPACE,
    INSCRIBED,
    LETHAL,
    NO_INFORMATION,
    Costmap,
    inflate,
    inflation_cost,
)
from agent.planning.fmm import FMMConfig, FMMPlanner
from agent.planning.grid import GridConfig, GridPlanner
from agent.planning.map_io import MapFileInfo, MapFormatError, OccupancyMap, load_map_yaml, save_map_yaml
from agent.planning.medial_axis import MedialAxisConfig, MedialAxisPlanner
from agent.planning.metrics import PathStats, clearance_field_m, path_stats
from agent.planning.registry import PLANNERS, get_planner, register_planner
from agent.planning.result import Planner, PlanResult, PlanStatus, path_length_m

register_planner("fmm", FMMPlanner)
register_planner("medial-axis", MedialAxisPlanner)
register_planner("grid", GridPlanner)

__all__ = [
    "FREE_SPACE",
    "INSCRIBED",
    "LETHAL",
    "NO_INFORMATION",
    "PLANNERS",
    "Costmap",
    "FMMConfig",
    "FMMPlanner",
    "GridConfig",
    "GridPlanner",
    "MapFileInfo",
    "MapFormatError",
    "MedialAxisConfig",
    "MedialAxisPlanner",
    "OccupancyMap",
    "PathStats",
    "PlanResult",
    "PlanStatus",
    "Planner",
    "get_planner",
    "inflate",
    "inflation_cost",
    "clearance_field_m",
    "path_stats",
    "load_map_yaml",
    "path_length_m",
    "register_planner",
    "save_map_yaml",
]
