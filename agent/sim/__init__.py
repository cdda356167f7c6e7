"""Built-in apartment simulator: world generation, renderer, actions, episodes and metrics."""

from agent.sim.env import SimConfig, SimEnv, StepResult
from agent.sim.frame import Action, Frame, InstanceMeta
from agent.sim.generate import generate_scene
from agent.sim.occupancy import GeodesicField, OccupancyGrid, build_occupancy, geodesic_field
from agent.sim.world import Door, Instance, Part, Room, Scene, Surface

__all__ = [
    "Action",
    "Door",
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
    "Surface",
    "build_occupancy",
    "generate_scene",
    "geodesic_field",
]
