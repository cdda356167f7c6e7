"""The evaluation protocols: suites, splits and their camera / budget settings."""

from __future__ import annotations

from dataclasses import dataclass

PASTURE_SPLITS: tuple[str, ...] = (
    "uncommon",
    "appearance",
    "appearance-distract",
    "spatial",
    "spatial-distract",
    "hidden",
    "hidden-distract",
)


@dataclass(frozen=True, slots=True)
class SuiteSpec:
    """One benchmark protocol."""

    name: str
    splits: tuple[str, ...]
    default_split: str
    width: int
    height: int
    hfov_deg: float
    max_steps: int
    start_tilt_deg: float
    """Camera tilt at the start; negative looks down (RoboTHOR starts 30 degrees down)."""
    success_distance_m: float = 1.0


SUITES: dict[str, SuiteSpec] = {
    "robothor": SuiteSpec("robothor", ("val",), "val", 640, 480, 79.0, 500, -30.0),
    "pasture": SuiteSpec("pasture", PASTURE_SPLITS, "uncommon", 640, 480, 90.0, 250, 0.0),
}


def parse_suite(text: str) -> tuple[SuiteSpec, list[str]]:
    """``"robothor"``, ``"pasture"`` (all seven splits) or ``"pasture:hidden"`` -> (spec, splits).

    Raises ValueError with the valid names on an unknown suite or split.
    """
    name, _, split = text.partition(":")
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r} (choose from {', '.join(SUITES)})")
    spec = SUITES[name]
    if not split:
        return spec, list(spec.splits)
    if split not in spec.splits:
        raise ValueError(f"unknown split {split!r} for suite {name} (choose from {', '.join(spec.splits)})")
    return spec, [split]


def success_min_pixels(width: int, height: int) -> int:
    """k: target pixels needed for "in view": ``max(1, round(W*H / 30720))``, i.e. 10 pixels at 640x480."""
    return max(1, round(width * height / 30720))
