"""Built-in apartment simulator: world generation, renderer, actions, episodes and metrics.

Public API (see docs/sim.md): ``generate_scene``, ``Scene``, ``SimEnv``, ``SimConfig``, ``Frame``,
``InstanceMeta``, ``Action``; episodes (``make_episode``, ``get_episode``, ``episode_env``, ``Episode``) and the
suites (``SUITES``, ``parse_suite``, ``success_min_pixels``). Category names live in ``agent.sim.catalog``.
"""

from agent.sim.env import SimConfig, SimEnv, StepResult
from agent.sim.episodes import Episode, episode_env, episode_field, get_episode, make_episode, random_start
from agent.sim.frame import Action, Frame, InstanceMeta
from agent.sim.generate import generate_scene
from agent.sim.metrics import StopCheck, check_success, soft_spl, spl
from agent.sim.occupancy import GeodesicField, OccupancyGrid, build_occupancy, geodesic_field
from agent.sim.suites import PASTURE_SPLITS, SUITES, SuiteSpec, parse_suite, success_min_pixels
from agent.sim.world import Door, Instance, Part, Room, Scene, Surface

__all__ = [
    "PASTURE_SPLITS",
    "SUITES",
    "Action",
    "Door",
    "Episode",
    "Frame",
    "GeodesicField",
    "Instance",
    "InstanceMeta",
    "OccupancyGrid",
    "Part",
    "Room",
    "Scene",
    "SimConfig",
    "SimEnv",
    "StepResult",
    "StopCheck",
    "SuiteSpec",
    "Surface",
    "build_occupancy",
    "check_success",
    "episode_env",
    "episode_field",
    "generate_scene",
    "geodesic_field",
    "get_episode",
    "make_episode",
    "parse_suite",
    "random_start",
    "soft_spl",
    "spl",
    "success_min_pixels",
]
