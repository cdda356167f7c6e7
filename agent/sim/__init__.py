"""Built-in apartment simulator: world generation, renderer, actions, episodes and metrics."""

from agent.sim.frame import Action, Frame, InstanceMeta

__all__ = ["Action", "Frame", "InstanceMeta"]
