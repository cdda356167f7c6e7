"""Frontier policies: ESC's commonsense PSL scoring, the nearest-frontier baseline, and their priors."""

from agent.policy.base import FrontierPolicy, PolicyInput, ScoredFrontier, available_policies, get_policy
from agent.policy.commonsense import EscPolicy, EscWeights, NearestFrontierPolicy, distance_score, near_max
from agent.policy.geodesic import GeodesicField
from agent.policy.knowledge import (
    ROOM_TYPES,
    KnowledgeFile,
    PriorSource,
    TargetPriors,
    default_knowledge_path,
    norm_name,
)
from agent.policy.llm import LLMConfig, LLMPriorSource
from agent.policy.priors import PriorProvider
from agent.policy.psl import GroundRules, objective, solve

__all__ = [
    "ROOM_TYPES",
    "EscPolicy",
    "EscWeights",
    "FrontierPolicy",
    "GeodesicField",
    "GroundRules",
    "KnowledgeFile",
    "LLMConfig",
    "LLMPriorSource",
    "NearestFrontierPolicy",
    "PolicyInput",
    "PriorProvider",
    "PriorSource",
    "ScoredFrontier",
    "TargetPriors",
    "available_policies",
    "default_knowledge_path",
    "distance_score",
    "get_policy",
    "near_max",
    "norm_name",
    "objective",
    "solve",
]
