"""A bench navigation method built with given ``--method-opt`` options, for the option tests."""

from __future__ import annotations

from agent.bench import MethodContext
from agent.control.bench_methods import NavMethod


def nav_method(**options: str) -> NavMethod:
    """The nearest-frontier method with the sim initiator and first-detection confirmation (cheap to build)."""
    return NavMethod(
        MethodContext(seed=0, options=dict(options)),
        policy="nearest",
        perception="initiator",
        rule="single",
        initiator="sim",
    )
