"""The chain of prior sources the policy asks: knowledge file, then the optional LLM, then uniform."""

from __future__ import annotations

import logging

from agent.policy.knowledge import ROOM_TYPES, KnowledgeFile, PriorSource, TargetPriors, norm_name

log = logging.getLogger(__name__)


class PriorProvider:
    """Resolves a target's priors; an unknown target gets uniform priors and one warning per target."""

    def __init__(self, sources: list[PriorSource] | None = None, rooms: tuple[str, ...] = ROOM_TYPES):
        self.sources: list[PriorSource] = sources if sources is not None else [KnowledgeFile()]
        self.rooms = rooms
        self._warned: set[str] = set()
        self._memo: dict[str, TargetPriors] = {}

    def get(self, target: str) -> TargetPriors:
        k = norm_name(target)
        if k in self._memo:
            return self._memo[k]
        for src in self.sources:
            found = src.lookup(target)
            if found is not None:
                self._memo[k] = found
                return found
        if k not in self._warned:
            self._warned.add(k)
            log.warning(
                "no commonsense priors for %r: using uniform priors (exploration by distance only)", target
            )
        # uniform: every room and neighbour equally likely, so none of them says anything: no semantic rules
        uniform = TargetPriors(target, {}, {}, "uniform")
        self._memo[k] = uniform
        return uniform
