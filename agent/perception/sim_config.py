"""Configs, error-model defaults and PROFILES of the simulated backends (no simulator import, so the
navigation layer can read PROFILES without pulling in agent.sim).

The error models of the simulated initiator and validator, with rationales:

The defaults are patterned on published behaviour of GLIP-T (initiator) and InstructBLIP (validator): GLIP's
AP on small objects is a fraction of its AP on large ones, it grounds the noun and largely ignores adjectives
and relations, and it confuses visually similar categories; InstructBLIP answers yes/no about colour and size
reliably but spatial relations poorly, and is better on close, large crops. The numbers are design choices,
not measurements of those models; docs/perception.md lists them with one rationale each.

Probabilities are at the reference threshold ``reference_threshold``: a detection is emitted there with the
stated probability. Scores are ``sigmoid(logit(t_ref) + spread * (probit(p) + eps))``, eps ~ N(0, 1), so a
proposal that is more likely to be right also scores higher, and lowering the threshold adds proposals.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

# Look-alikes: category -> categories a GLIP-class detector mistakes it for (symmetric, see ``lookalikes``).
# Shape and context, not name: cup-like vessels, bottle-like containers, flat dark rectangles, round
# fruit and balls.
LOOKALIKE_TABLE: dict[str, tuple[str, ...]] = {
    "Mug": ("Cup", "Bowl", "Vase"),
    "Cup": ("Bowl",),
    "Bowl": ("Plate", "Pot"),
    "Vase": ("Bottle", "Candle", "SprayBottle"),
    "SprayBottle": ("Bottle", "SoapBottle"),
    "Laptop": ("Book", "Newspaper", "Television"),
    "Television": ("Picture", "Painting"),
    "Picture": ("Painting",),
    "AlarmClock": ("Clock", "CellPhone", "TissueBox"),
    "Apple": ("Tomato", "BasketBall"),
    "BasketBall": ("Ball", "Pillow"),
    "HousePlant": ("Plant", "Statue", "Vase"),
    "GarbageCan": ("Bucket", "Box", "Pot"),
    "BaseballBat": ("Broom", "Bread", "RemoteControl"),
    "CellPhone": ("RemoteControl",),
    "Sofa": ("ArmChair",),
    "Pillow": ("Cushion",),
}


def lookalikes(category: str) -> frozenset[str]:
    """Categories that ``category`` is confused with, either way round (excluding itself)."""
    out = set(LOOKALIKE_TABLE.get(category, ()))
    out |= {k for k, v in LOOKALIKE_TABLE.items() if category in v}
    out.discard(category)
    return frozenset(out)


@dataclass(frozen=True, slots=True)
class SimInitiatorConfig:
    """Simulated GLIP-class detector. Distances in metres, areas in pixels, probabilities 0-1."""

    seed: int = 0
    """Episode seed; draws are deterministic per (seed, step, instance, phrase)."""
    threshold: float = 0.35
    """Score threshold when the prompts give none (GroundingDINO's customary box threshold)."""
    reference_threshold: float = 0.35
    """Threshold at which the probabilities below hold."""
    score_spread: float = 1.0
    """Logit-space spread of scores; larger means the threshold separates right from wrong less sharply."""
    recall_max: float = 0.9
    """Recall of a large, near, unoccluded instance: open-vocabulary detectors miss some even then."""
    area50_px: float = 400.0
    """Visible area at which recall is half of ``recall_max``: open-vocabulary detectors' AP on small COCO
    objects is about half their AP on large ones, and a 20x20 px object is small at 640x480."""
    area_slope: float = 1.5
    """Steepness of recall in log-area: 11% of ``recall_max`` at a quarter of ``area50_px``,
    89% at four times it."""
    distance_free_m: float = 3.0
    """Recall does not fall with distance up to here (area already accounts for most of it)."""
    distance_scale_m: float = 3.0
    """Beyond ``distance_free_m`` recall decays as exp(-extra / scale): blur, low resolution, clutter."""
    occlusion_penalty: float = 0.7
    """Recall is multiplied by (1 - penalty * occluded fraction): partly hidden objects are often missed."""
    lookalike_rate: float = 0.3
    """Chance, relative to recall, that a look-alike (Cup for Mug) is proposed under the target's label."""
    attribute_leak: float = 0.85
    """Relative chance a same-category instance with the wrong colour/size/material is proposed as the
    target: GLIP grounds the noun and mostly ignores adjectives, so distractors fool it."""
    relation_leak: float = 0.95
    """Same for a wrong spatial relation: grounding models hardly use relations at all."""
    hallucination_rate: float = 0.03
    """Per-frame chance of a target-label box on background (no target pixels under it)."""
    room_acc_featureless: float = 0.35
    """Chance of naming the right room when no objects are in view (bare walls and floor)."""
    room_acc_max: float = 0.85
    """Chance of naming the right room in a view full of objects."""
    room_objects_scale: float = 2.0
    """Visible objects at which room accuracy has closed 63% of the gap to ``room_acc_max``."""
    room_confusion: float = 0.6
    """When the room is not read right, chance a wrong prompted room is named (else none)."""
    room_score_margin: float = 1.0
    """Logit bonus of a right room's score over a wrong one: higher thresholds drop misreads first."""
    box_jitter_frac: float = 0.05
    """Std of each box edge as a fraction of box size: detector boxes are not pixel-tight."""
    min_area_px: int = 4
    """Instances with fewer visible pixels are never detected."""
    emit_masks: bool = True
    """Attach the instance's visible pixels as the detection mask (hallucinations get none)."""


@dataclass(frozen=True, slots=True)
class OracleInitiatorConfig:
    """Zero-error detector: every visible prompted instance, target only if it matches the description."""

    threshold: float = 0.5
    """Unused by the oracle (all its scores are 1.0); present for the Initiator protocol."""
    min_area_px: int = 1
    """Instances with fewer visible pixels are not reported."""
    seed: int = 0


@dataclass(frozen=True, slots=True)
class SimValidatorConfig:
    """Simulated InstructBLIP-class yes/no reviewer. Metres, pixels, probabilities 0-1."""

    seed: int = 0
    """Episode seed; draws are independent of the initiator's (own stream) and deterministic per step."""
    tpr_max: float = 0.95
    """Agrees with a true target seen close and large: VQA yes/no on a clear crop is reliable."""
    tpr_min: float = 0.7
    """Agrees with a true target seen far and small: low-resolution crops make it unsure."""
    lookalike_fpr_max: float = 0.35
    """Agrees with a look-alike (Cup asked as Mug) seen far and small."""
    lookalike_fpr_min: float = 0.05
    """Agrees with a look-alike seen close and large."""
    other_fpr: float = 0.03
    """Agrees with a box on something unrelated or on background (hallucinations): rarely."""
    attribute_fpr: float = 0.1
    """Agrees with a right-category distractor of wrong colour/size/material: BLIP models read those well."""
    relation_fpr: float = 0.45
    """Agrees with a right-category, right-attribute distractor in the wrong relation: spatial VQA is weak."""
    area50_px: float = 150.0
    """Reviewed-instance area at which reliability is half: the crop is upsampled, so this is smaller
    than the initiator's."""
    area_slope: float = 1.5
    """Steepness of reliability in log-area."""
    distance_free_m: float = 2.0
    """Reliability does not fall with distance up to here."""
    distance_scale_m: float = 3.0
    """Beyond it reliability decays as exp(-extra / scale)."""
    present_tpr: float = 0.6
    """Frame-level: says the target is present (MISSED) when a matching instance is in view, times
    reliability: whole-frame questions about small objects are harder than crop questions."""
    present_fpr: float = 0.03
    """Frame-level: says the target is present when none is in view."""
    present_lookalike_fpr: float = 0.1
    """Frame-level: says present when only a look-alike or a distractor of the target is in view."""
    score_spread: float = 1.0
    """Logit-space spread of p_yes around the agree threshold."""
    agree_threshold: float = 0.5
    """p_yes at or above which the answer is yes."""
    visual_prompt: Literal["crop", "box"] = "crop"
    """What the validator is shown: a crop around the box or the frame with the box drawn."""
    crop_margin_frac: float = 0.15
    """Margin added around the box on each side for the crop, as a fraction of box size."""
    min_fill: float = 0.1
    """Fraction of the box an instance must fill to be what the box shows (else background)."""


@dataclass(frozen=True, slots=True)
class NoneValidatorConfig:
    """The no-validator baseline: agrees with every proposal, never reports a miss."""

    seed: int = 0


def _perfect_initiator() -> dict[str, float]:
    return {
        "recall_max": 1.0,
        "area50_px": 1.0,
        "area_slope": 50.0,
        "distance_free_m": 1e6,
        "occlusion_penalty": 0.0,
        "lookalike_rate": 0.0,
        "attribute_leak": 0.0,
        "relation_leak": 0.0,
        "hallucination_rate": 0.0,
        "room_acc_featureless": 1.0,
        "room_acc_max": 1.0,
        "box_jitter_frac": 0.0,
    }


@dataclass(frozen=True, slots=True)
class PerceptionProfile:
    """A named preset: option overrides for the sim initiator and sim validator."""

    name: str
    description: str
    initiator: dict[str, float] = field(default_factory=dict)
    validator: dict[str, float] = field(default_factory=dict)


PROFILES: dict[str, PerceptionProfile] = {
    p.name: p
    for p in (
        PerceptionProfile("glip-like", "the defaults: GLIP-class initiator, InstructBLIP-class validator"),
        PerceptionProfile(
            "strong-validator",
            "validator near-perfect on crops, still weaker on relations",
            validator={
                "tpr_max": 0.99,
                "tpr_min": 0.9,
                "lookalike_fpr_max": 0.08,
                "lookalike_fpr_min": 0.01,
                "other_fpr": 0.005,
                "attribute_fpr": 0.02,
                "relation_fpr": 0.2,
                "present_tpr": 0.85,
            },
        ),
        PerceptionProfile(
            "weak-validator",
            "validator barely better than chance on hard cases",
            validator={
                "tpr_max": 0.8,
                "tpr_min": 0.55,
                "lookalike_fpr_max": 0.5,
                "lookalike_fpr_min": 0.2,
                "other_fpr": 0.1,
                "attribute_fpr": 0.35,
                "relation_fpr": 0.7,
                "present_tpr": 0.35,
                "present_fpr": 0.08,
            },
        ),
        PerceptionProfile(
            "noisy-initiator",
            "initiator with more confusions and hallucinations (OWL-ViT-like on small objects)",
            initiator={
                "lookalike_rate": 0.6,
                "hallucination_rate": 0.1,
                "area50_px": 800.0,
                "room_acc_featureless": 0.2,
                "room_acc_max": 0.7,
            },
        ),
        PerceptionProfile(
            "perfect",
            "both models error-free: the sim upper bound",
            initiator=_perfect_initiator(),
            validator={
                "tpr_max": 1.0,
                "tpr_min": 1.0,
                "lookalike_fpr_max": 0.0,
                "lookalike_fpr_min": 0.0,
                "other_fpr": 0.0,
                "attribute_fpr": 0.0,
                "relation_fpr": 0.0,
                "present_tpr": 1.0,
                "present_fpr": 0.0,
                "present_lookalike_fpr": 0.0,
                "area50_px": 1.0,
                "area_slope": 50.0,
                "distance_free_m": 1e6,
            },
        ),
    )
}


def profile(name: str) -> PerceptionProfile:
    if name not in PROFILES:
        raise ValueError(f"unknown perception profile {name!r}; choose one of {', '.join(PROFILES)}")
    return PROFILES[name]
