"""Deterministic random draws for the simulated models, keyed by what is being judged.

Keys are (seed, step, stream, instance id, phrase), so a draw does not depend on call order, on which other
prompts were given, or on whether the frame is seen whole or as a zoomed crop; the initiator and validator
use different streams, so their errors are independent given the instance.
"""

from __future__ import annotations

import math
import zlib
from statistics import NormalDist

import numpy as np

STREAM_INITIATOR = 1
STREAM_VALIDATOR = 2
STREAM_HALLUCINATION = 3
STREAM_ROOM = 4
STREAM_BOX = 5

_NORMAL = NormalDist()
_EPS = 1e-6


def rng_for(seed: int, step: int, stream: int, key: int = 0, phrase: str = "") -> np.random.Generator:
    words = [
        seed & 0xFFFFFFFF,
        (seed >> 32) & 0xFFFFFFFF,
        step & 0xFFFFFFFF,
        stream,
        key & 0xFFFFFFFF,
        zlib.crc32(phrase.encode()),
    ]
    return np.random.default_rng(words)


def probit(p: float) -> float:
    return _NORMAL.inv_cdf(min(max(p, _EPS), 1.0 - _EPS))


def logit(p: float) -> float:
    p = min(max(p, _EPS), 1.0 - _EPS)
    return math.log(p / (1.0 - p))


def sigmoid(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z)) if z >= 0 else math.exp(z) / (1.0 + math.exp(z))


def latent_score(p: float, eps: float, reference: float, spread: float) -> float:
    """A score in (0, 1) that is >= ``reference`` with probability ``p`` over eps ~ N(0, 1)."""
    return sigmoid(logit(reference) + spread * (probit(p) + eps))


def logistic_area(area_px: float, area50_px: float, slope: float) -> float:
    """0-1, half at ``area50_px``, logistic in log-area."""
    if area_px <= 0:
        return 0.0
    return sigmoid(slope * (math.log(area_px) - math.log(max(area50_px, 1e-9))))


def distance_factor(distance_m: float, free_m: float, scale_m: float) -> float:
    return math.exp(-max(0.0, distance_m - free_m) / max(scale_m, 1e-9))
