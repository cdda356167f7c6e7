"""Benchmark harness: method registry, episode runner, metrics aggregation and the ``drnav bench`` CLI."""

from agent.bench.registry import (
    EpisodeTask,
    Method,
    MethodContext,
    MethodSpec,
    Privileged,
    available_methods,
    get_method_spec,
    register_method,
)

__all__ = [
    "EpisodeTask",
    "Method",
    "MethodContext",
    "MethodSpec",
    "Privileged",
    "available_methods",
    "get_method_spec",
    "register_method",
]
