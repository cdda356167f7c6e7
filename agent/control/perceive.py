"""How a method perceives: the initiator alone (FBE, ESC, oracle perception) or Doubly Right.

Both return a ``PerceptionStep`` so the navigator treats them alike. Initiator-only steps carry no verdicts,
confirm nothing and reject nothing: the navigator's confirmation rule (``consistent`` or ``single``) decides.
"""

from __future__ import annotations

import time
from typing import Any, Protocol

from agent.perception import DoublyRight, Initiator, PerceptionStep, Prompts


class Perceiver(Protocol):
    name: str

    def reset(self, seed: int) -> None: ...

    def process(self, frame: Any, prompts: Prompts) -> PerceptionStep: ...


class InitiatorOnly:
    """The initiator's proposals, unreviewed."""

    def __init__(self, initiator: Initiator):
        self.initiator = initiator
        self.name = f"initiator:{initiator.name}"

    def reset(self, seed: int) -> None:
        if hasattr(self.initiator, "reset"):
            self.initiator.reset(seed)

    def process(self, frame: Any, prompts: Prompts) -> PerceptionStep:
        t0 = time.perf_counter()
        dets = self.initiator.detect(frame, prompts)
        ms = (time.perf_counter() - t0) * 1e3
        thr = prompts.threshold if prompts.threshold is not None else float(self.initiator.threshold)
        return PerceptionStep(
            dets,
            [],
            None,
            [],
            False,
            "",
            step=int(getattr(frame, "step", -1)),
            initiator_ms=ms,
            thresholds_tried=[thr],
        )


class DoublyRightPerceiver:
    """Initiator proposals reviewed by the validator (Algorithm 1)."""

    def __init__(self, dr: DoublyRight):
        self.dr = dr
        self.name = f"doubly-right:{dr.initiator.name}+{dr.validator.name}"

    def reset(self, seed: int) -> None:
        self.dr.reset(seed)

    def process(self, frame: Any, prompts: Prompts) -> PerceptionStep:
        return self.dr.process(frame, prompts)
