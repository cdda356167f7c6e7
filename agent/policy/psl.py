"""Closed-form MAP inference for ESC's frontier-choice PSL program.

Each frontier f has one open atom ``Choose(f)`` = y in [0, 1]. Grounded rules with Łukasiewicz semantics and
squared hinge potentials (Bach et al., "Hinge-Loss Markov Random Fields and Probabilistic Soft Logic"):

- positive rule ``body -> Choose(f)`` with truth ``b``: distance to satisfaction ``max(0, b - y)``;
- negative rule ``body -> !Choose(f)``: ``max(0, b - (1 - y)) = max(0, y - (1 - b))``;
- the prior ``!Choose(f)`` with weight ``w0``: ``max(0, y)``.

Frontiers share no rule, so MAP inference splits per frontier into a 1-D convex piecewise-quadratic problem,
minimise ``sum_k w_k * hinge_k(y)^2``. Between breakpoints the active set is fixed and the minimiser is a
weighted mean, so the exact solution is found by checking every interval (no iterative solver).
ESC's sum-to-one constraint over all Choose atoms only shifts every frontier by the same amount when the total
weights match, so it does not change the ranking, which is all the agent uses.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)
class GroundRules:
    """The grounded rules of one frontier."""

    pos_w: list[float] = field(default_factory=list)
    pos_b: list[float] = field(default_factory=list)
    neg_w: list[float] = field(default_factory=list)
    neg_b: list[float] = field(default_factory=list)

    def positive(self, weight: float, body: float) -> None:
        if weight > 0.0 and body > 0.0:
            self.pos_w.append(weight)
            self.pos_b.append(min(1.0, body))

    def negative(self, weight: float, body: float) -> None:
        if weight > 0.0 and body > 0.0:
            self.neg_w.append(weight)
            self.neg_b.append(min(1.0, body))


def objective(rules: GroundRules, y: float, prior_weight: float) -> float:
    """The squared-hinge energy of ``rules`` at ``Choose(f) = y``."""
    e = prior_weight * y * y
    for w, b in zip(rules.pos_w, rules.pos_b, strict=True):
        e += w * max(0.0, b - y) ** 2
    for w, b in zip(rules.neg_w, rules.neg_b, strict=True):
        e += w * max(0.0, y - (1.0 - b)) ** 2
    return e


def solve(rules: GroundRules, prior_weight: float = 0.1) -> float:
    """The exact minimiser y* in [0, 1] of the frontier's energy."""
    # every term as w * (y - t)^2, active on one side of its target t
    up_w = np.asarray(rules.pos_w, dtype=np.float64)  # active while y < t
    up_t = np.asarray(rules.pos_b, dtype=np.float64)
    dn_w = np.concatenate([np.asarray(rules.neg_w, dtype=np.float64), [prior_weight]])  # active while y > t
    dn_t = np.concatenate([1.0 - np.asarray(rules.neg_b, dtype=np.float64), [0.0]])
    bps = np.unique(np.clip(np.concatenate([[0.0, 1.0], up_t, dn_t]), 0.0, 1.0))
    best_y, best_e = 0.0, np.inf
    for lo, hi in zip(bps[:-1], bps[1:], strict=True):
        mid = 0.5 * (lo + hi)
        a_up = up_t > mid
        a_dn = dn_t < mid
        wsum = up_w[a_up].sum() + dn_w[a_dn].sum()
        if wsum <= 0.0:
            y = lo
        else:
            y = (np.dot(up_w[a_up], up_t[a_up]) + np.dot(dn_w[a_dn], dn_t[a_dn])) / wsum
            y = float(min(hi, max(lo, y)))
        e = objective(rules, y, prior_weight)
        if e < best_e - 1e-15:
            best_y, best_e = y, e
    if len(bps) == 1:  # all breakpoints coincide
        best_y = float(bps[0])
    return float(best_y)
