"""Bench navigation methods built with given ``--method-opt`` options, for the option tests."""

from __future__ import annotations

from agent.bench import MethodContext
from agent.control.bench_methods import NavMethod


def nav_method(**options: str) -> NavMethod:
    """The nearest-frontier method with the sim initiator and first-detection confirmation (cheap to build)."""
    return _method(options, policy="nearest", perception="initiator", rule="single")


def doubly_right_method(**options: str) -> NavMethod:
    """The ``doubly-right`` method: ESC frontiers, sim initiator and validator, confirmed when the validator agrees."""
    return _method(options, policy="esc", perception="doubly-right", rule="validator")


def _method(options: dict[str, str], **kind: str) -> NavMethod:
    return NavMethod(MethodContext(seed=0, options=dict(options)), initiator="sim", **kind)  # type: ignore[arg-type]
