"""One call that builds the Doubly Right pipeline from names, a profile and option overrides.

This is what the agent and the benchmark methods use: ``--initiator``, ``--validator``,
``--perception-profile`` and per-backend options map onto it. Profiles set the sim backends' error models;
explicit options override them. A profile given with an hf backend is applied only to the sim side.
"""

from __future__ import annotations

from typing import Any

from agent.perception.doubly_right import DoublyRight, DoublyRightConfig
from agent.perception.registry import get_initiator, get_validator
from agent.perception.sim_config import profile as get_profile

SEEDED = {"sim", "oracle", "none"}
"""Backends whose config takes an episode ``seed``."""


def build_doubly_right(
    initiator: str = "sim",
    validator: str = "sim",
    *,
    profile: str = "glip-like",
    seed: int = 0,
    initiator_options: dict[str, Any] | None = None,
    validator_options: dict[str, Any] | None = None,
    config: DoublyRightConfig | None = None,
) -> DoublyRight:
    """``DoublyRight(get_initiator(initiator, ...), get_validator(validator, ...), config)``."""
    prof = get_profile(profile)
    i_opts: dict[str, Any] = dict(prof.initiator) if initiator == "sim" else {}
    v_opts: dict[str, Any] = dict(prof.validator) if validator == "sim" else {}
    if initiator in SEEDED:
        i_opts["seed"] = seed
    if validator in SEEDED:
        v_opts["seed"] = seed
    i_opts.update(initiator_options or {})
    v_opts.update(validator_options or {})
    return DoublyRight(get_initiator(initiator, **i_opts), get_validator(validator, **v_opts), config)
