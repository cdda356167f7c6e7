"""The mission loop (ESC behaviours over the semantic map, FMM stepping, Doubly Right goals) and the agent."""

from agent.control.navigator import NavConfig, NavGoal, Navigator, StepInfo
from agent.control.perceive import DoublyRightPerceiver, InitiatorOnly, Perceiver
from agent.control.stepping import StepConfig, follow, short_term_goal, tilt_toward, turn_toward
from agent.control.targets import Candidate, CandidateSet, ConfirmConfig

__all__ = [
    "Candidate",
    "CandidateSet",
    "ConfirmConfig",
    "DoublyRightPerceiver",
    "InitiatorOnly",
    "NavConfig",
    "NavGoal",
    "Navigator",
    "Perceiver",
    "StepConfig",
    "StepInfo",
    "follow",
    "short_term_goal",
    "tilt_toward",
    "turn_toward",
]
