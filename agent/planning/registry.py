"""Planners by name: ``get_planner("fmm" | "medial-axis" | "grid", **config)``."""

from __future__ import annotations

from collections.abc import Callable

from agent.planning.result import Planner

PLANNERS: dict[str, Callable[..., Planner]] = {}


def register_planner(name: str, factory: Callable[..., Planner]) -> None:
    """Add a planner factory (called with the planner's config keywords) under ``name``."""
    if name in PLANNERS and PLANNERS[name] is not factory:
        raise ValueError(f"planner {name!r} is already registered")
    PLANNERS[name] = factory


def get_planner(name: str, **config: object) -> Planner:
    """A new planner instance; ``ValueError`` for an unknown name or config key."""
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r} (choose from {', '.join(sorted(PLANNERS))})")
    try:
        return PLANNERS[name](**config)
    except TypeError as e:
        raise ValueError(f"bad config for planner {name!r}: {e}") from None
