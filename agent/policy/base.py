"""The frontier-policy interface and its registry by name."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from agent.mapping import Frontier, SemanticMap


@dataclass(frozen=True, slots=True)
class PolicyInput:
    """What a policy sees when it chooses the next frontier."""

    map: SemanticMap
    frontiers: list[Frontier]
    robot_xy_m: tuple[float, float]
    target: str
    """Target category (CamelCase or free words; priors match case/space-insensitively)."""
    excluded_xy_m: list[tuple[float, float]] = field(default_factory=list)
    """Frontier goals abandoned earlier (stuck or unreachable); frontiers within ``exclude_radius_m`` are dropped."""
    exclude_radius_m: float = 0.6


@dataclass(frozen=True, slots=True)
class ScoredFrontier:
    frontier: Frontier
    score: float
    """Higher is better; comparable only within one call."""
    distance_m: float
    """Geodesic distance from the robot (Euclidean where no path is known)."""
    terms: dict[str, float] = field(default_factory=dict)
    """Per-term evidence (``object``, ``room``, ``distance``) for display and logs."""


class FrontierPolicy(Protocol):
    name: str

    def rank(self, inp: PolicyInput) -> list[ScoredFrontier]:
        """The usable frontiers, best first (empty when none is usable)."""
        ...


_REGISTRY: dict[str, Callable[..., FrontierPolicy]] = {}


def register_policy(name: str) -> Callable[[Callable[..., FrontierPolicy]], Callable[..., FrontierPolicy]]:
    def deco(factory: Callable[..., FrontierPolicy]) -> Callable[..., FrontierPolicy]:
        _REGISTRY[name] = factory
        return factory

    return deco


def get_policy(name: str, **config: object) -> FrontierPolicy:
    """Build the policy registered as ``name`` (``esc`` or ``nearest``)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown frontier policy {name!r} (choose from {', '.join(sorted(_REGISTRY))})")
    return _REGISTRY[name](**config)


def available_policies() -> list[str]:
    return sorted(_REGISTRY)
