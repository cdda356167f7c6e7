"""Success rule and navigation metrics (SR, SPL, SoftSPL, DTG) with 95% confidence intervals.

- Success: Stop while some target instance has at least ``k`` pixels in the instance image
  (:func:`agent.sim.suites.success_min_pixels`, 10 at 640x480) AND the robot's true position is within the
  success distance (1.0 m) of that same instance's footprint, horizontally.
- SPL = S * l / max(p, l), with l the geodesic distance from the start to the success region and p the path
  length actually travelled.
- SoftSPL = max(0, 1 - d_T / l) * l / max(p, l), with d_T the geodesic distance to the region at the end.
- DTG = d_T, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.sim.region import footprint_distance_m
from agent.sim.world import Scene


@dataclass(frozen=True, slots=True)
class StopCheck:
    success: bool
    pixels: int
    """Largest target pixel count in the final frame."""
    distance_m: float
    """Horizontal distance to the nearest target instance's footprint, metres."""
    reason: str


def check_success(
    scene: Scene,
    instance_ids: np.ndarray,
    x_m: float,
    y_m: float,
    target_ids: list[int],
    min_pixels: int,
    success_distance_m: float,
) -> StopCheck:
    """Apply the success rule to the frame seen at Stop (``instance_ids``) from the true position."""
    counts = {t: int(np.count_nonzero(instance_ids == t)) for t in target_ids}
    dists = {t: footprint_distance_m(x_m, y_m, scene.instance(t).footprint()) for t in target_ids}
    for t in target_ids:
        if counts[t] >= min_pixels and dists[t] <= success_distance_m:
            return StopCheck(True, counts[t], dists[t], "ok")
    best_px = max(counts.values(), default=0)
    best_d = min(dists.values(), default=math.inf)
    if best_px < min_pixels:
        reason = "target not in view"
    else:
        reason = "target too far"
    return StopCheck(False, best_px, best_d, reason)


def spl(success: bool, geodesic_m: float, path_m: float) -> float:
    if not success:
        return 0.0
    return float(geodesic_m / max(path_m, geodesic_m)) if geodesic_m > 0 else 1.0


def soft_spl(geodesic_m: float, path_m: float, dtg_m: float) -> float:
    if geodesic_m <= 0:
        return 1.0
    progress = max(0.0, 1.0 - min(dtg_m, 1e9) / geodesic_m)
    return float(progress * geodesic_m / max(path_m, geodesic_m))


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95% Wilson score interval of a proportion."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_interval(values: list[float], n_resamples: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95% percentile bootstrap interval of the mean (seeded, so summaries are reproducible)."""
    if not values:
        return (0.0, 0.0)
    a = np.asarray(values, np.float64)
    rng = np.random.default_rng(seed)
    means = a[rng.integers(0, a.size, size=(n_resamples, a.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return (float(lo), float(hi))
