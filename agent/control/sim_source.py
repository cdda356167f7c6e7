"""The ``--sim`` robot: a generated apartment and the simulated camera/base, behind a small source API.

The agent process uses only ``observe``, ``step`` and ``load``; everything it gets is a ``Frame`` as a real
robot's camera and pose sensor would give (plus the instance metadata the simulated perception backends need).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from agent.geometry import Pose2D
from agent.sim import catalog
from agent.sim.env import SimConfig, SimEnv
from agent.sim.frame import Action, Frame
from agent.sim.generate import generate_scene
from agent.sim.occupancy import build_occupancy, main_component

log = logging.getLogger(__name__)


class SimSource:
    """One simulated robot in one apartment at a time."""

    def __init__(self, seed: int, config: SimConfig | None = None, world_priors: str = "default"):
        self.config = config or SimConfig()
        self.world_priors = world_priors
        self.seed = -1
        self.load(seed)

    def load(self, seed: int) -> None:
        """Generate the apartment of ``seed`` and place the robot at a seeded free start."""
        scene = generate_scene(seed, world_priors=self.world_priors)
        grid = build_occupancy(scene, self.config.agent_radius_m)
        comp = main_component(grid)
        ii, jj = np.nonzero(comp)
        if ii.size == 0:
            raise ValueError(f"apartment {seed} has no traversable space")
        rng = np.random.default_rng(seed)
        k = int(rng.integers(ii.size))
        x, y = grid.cell_to_world(int(ii[k]), int(jj[k]))
        start = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        self.scene = scene
        self.env = SimEnv(scene, self.config, start=start, grid=grid)
        self.seed = seed
        # every category the simulator knows, not just this apartment's: "no mug here" is for the robot to
        # find out, not a reason to refuse the goal
        self.categories = sorted(set(catalog.SMALL_OBJECT_CATEGORIES) | set(catalog.RECEPTACLES))
        log.info("apartment %d: %d rooms, %d instances", seed, len(scene.rooms), len(scene.instances))

    def observe(self) -> Frame:
        return self.env.observe()

    def step(self, action: Action) -> Frame:
        if self.env.stopped:
            # a Stop ends a mission, not the robot: keep standing where it is
            self.env.stopped = False
        return self.env.step(action).frame
