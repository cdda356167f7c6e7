"""Cold medial-axis queries of an earlier git revision and of this tree, interleaved in one process (goal 4).

The machine's load moves single timings by 2x, so a before/after of the cold time is only fair inside one
run. This script extracts ``agent/planning`` at ``--against`` (``git show``, nothing is checked out) into a
temporary package, and for the first N seeded pairs of every map (the pairs ``bench/planners.py`` uses)
answers each query on a fresh planner of both versions, alternating which goes first. Per version it reports
cold / skeletonize (the ``skeletonize`` time measured inside the same call, as ``bench/planners.py`` does):
the median over the N pairs of each round, then the median over the rounds; the median time spent outside
``skeletonize``; and how many of the two versions' paths are identical.

    .venv/bin/python bench/planners_cold_ab.py --against 4df71eb [--maps small_house,willow-full]
        [--samples 5] [--rounds 5] [--json-out FILE]
    .venv/bin/python bench/planners_cold_ab.py --against 4df71eb --paths 100   # identical warm paths?
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import agent.planning as current  # noqa: E402
from bench.planners import sample_pairs  # noqa: E402


def load_revision(rev: str, into: Path) -> ModuleType:
    """``agent.planning`` as it was at ``rev``, imported as a package of its own."""
    sha = subprocess.run(
        ["git", "-C", str(REPO), "rev-parse", "--short", rev], check=True, capture_output=True, text=True
    ).stdout.strip()
    name = f"planning_{sha}"
    files = subprocess.run(
        ["git", "-C", str(REPO), "ls-tree", "--name-only", f"{sha}:agent/planning"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout.split()
    pkg = into / name
    pkg.mkdir()
    for f in files:
        if not f.endswith(".py"):
            continue
        src = subprocess.run(
            ["git", "-C", str(REPO), "show", f"{sha}:agent/planning/{f}"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        (pkg / f).write_text(src.replace("agent.planning", name))
    sys.path.insert(0, str(into))
    return importlib.import_module(name)


def bench_map(yaml_path: Path, versions: dict[str, ModuleType], samples: int, rounds: int, seed: int) -> dict:
    maps = {k: m.Costmap.from_occupancy(m.load_map_yaml(yaml_path)) for k, m in versions.items()}
    pairs = sample_pairs(maps["after"], samples, seed)
    ratio: dict[str, list[list[float]]] = {k: [] for k in versions}
    outside: dict[str, list[float]] = {k: [] for k in versions}
    skel_ms: dict[str, list[float]] = {k: [] for k in versions}
    same = total = 0
    for rnd in range(rounds):
        for k in versions:
            ratio[k].append([])
        for s, g in pairs:
            order = list(versions) if rnd % 2 == 0 else list(versions)[::-1]
            paths = {}
            for k in order:
                r = versions[k].get_planner("medial-axis", allow_unknown=False).plan(maps[k], s, g)
                skel = float(r.extras.get("skeleton_ms", 0.0))
                if skel > 0:
                    ratio[k][-1].append(r.time_ms / skel)
                    outside[k].append(r.time_ms - skel)
                    skel_ms[k].append(skel)
                paths[k] = r.path_xy_m
            total += 1
            same += bool(np.array_equal(paths["before"], paths["after"]))
    out = {"map": yaml_path.stem, "pairs": len(pairs), "rounds": rounds, "identical_paths": [same, total]}
    for k in versions:
        out[k] = {
            "cold_over_skeleton": statistics.median(statistics.median(v) for v in ratio[k] if v),
            "outside_skeletonize_ms": statistics.median(outside[k]),
            "skeletonize_ms": statistics.median(skel_ms[k]),
        }
    return out


PATH_CONFIGS = {
    "default": {},
    "ma-paper": {"endpoint_choice": "nearest", "clearance_weight": 0.0, "smooth_window_cells": 6},
}


def compare_paths(yaml_path: Path, versions: dict[str, ModuleType], n_pairs: int, seed: int) -> list[dict]:
    """Warm queries as ``bench/planners.py`` runs them (one planner per version, every pair, then the replan
    from 0.25 m along the path), both lethal costs and both benchmarked configurations: identical paths?"""
    maps = {k: m.Costmap.from_occupancy(m.load_map_yaml(yaml_path)) for k, m in versions.items()}
    out = []
    for lethal_cost in (254, 253):
        pairs = sample_pairs(maps["after"], n_pairs, seed, lethal_cost)
        for label, cfg in PATH_CONFIGS.items():
            planners = {
                k: m.get_planner("medial-axis", allow_unknown=False, lethal_cost=lethal_cost, **cfg)
                for k, m in versions.items()
            }
            same = total = 0
            for s, g in pairs:
                starts = [s]
                while starts:
                    start = starts.pop()
                    res = {k: planners[k].plan(maps[k], start, g) for k in versions}
                    total += 1
                    a, b = res["before"], res["after"]
                    if a.ok and b.ok:
                        same += bool(np.array_equal(a.path_xy_m, b.path_xy_m))
                        if start is s:  # the replan, as bench/planners.py does it
                            d = b.path_xy_m[1] - b.path_xy_m[0]
                            step = min(1.0, 0.25 / max(float(np.hypot(*d)), 1e-9))
                            starts.append(tuple(b.path_xy_m[0] + d * step))
                    else:
                        same += a.ok == b.ok and a.status.value == b.status.value
            out.append({"lethal_cost": lethal_cost, "config": label, "identical": [same, total]})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", required=True, help="git revision to compare with (e.g. a commit id)")
    ap.add_argument("--maps-dir", default=str(REPO / ".." / "shared" / "maps"))
    ap.add_argument("--maps", default="")
    ap.add_argument("--samples", type=int, default=5, help="pairs per map (bench/planners.py uses 5)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json-out", default="")
    ap.add_argument(
        "--paths",
        type=int,
        default=0,
        help="instead of timing: compare the paths of N warm pairs (+ replans) per map, both lethal costs",
    )
    args = ap.parse_args()
    names = [n for n in args.maps.split(",") if n]
    yamls = [y for y in sorted(Path(args.maps_dir).glob("*.yaml")) if not names or y.stem in names]
    with tempfile.TemporaryDirectory() as tmp:
        versions = {"before": load_revision(args.against, Path(tmp)), "after": current}
        if args.paths:
            for y in yamls:
                for row in compare_paths(y, versions, args.paths, args.seed):
                    print(
                        f"{y.stem:16} lethal_cost {row['lethal_cost']} {row['config']:8} identical paths "
                        f"{row['identical'][0]}/{row['identical'][1]}",
                        flush=True,
                    )
            return 0
        results = [bench_map(y, versions, args.samples, args.rounds, args.seed) for y in yamls]
    print(
        f"{'map':16} {'cold/skel before':>16} {'after':>6} {'outside skel ms before':>22} {'after':>6} "
        f"{'skel ms before':>14} {'after':>6} {'identical paths':>15}"
    )
    for r in results:
        b, a = r["before"], r["after"]
        print(
            f"{r['map']:16} {b['cold_over_skeleton']:16.2f} {a['cold_over_skeleton']:6.2f} "
            f"{b['outside_skeletonize_ms']:22.2f} {a['outside_skeletonize_ms']:6.2f} "
            f"{b['skeletonize_ms']:14.2f} {a['skeletonize_ms']:6.2f} "
            f"{r['identical_paths'][0]:>8}/{r['identical_paths'][1]}"
        )
    text = json.dumps({"against": args.against, "maps": results}, indent=1)
    print(text)
    if args.json_out:
        Path(args.json_out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
