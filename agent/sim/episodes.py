"""Episodes: deterministic from (suite, split, seed, index), stored as JSON, cached on disk.

An episode names a scene by its generator seed plus small edits (instances removed, distractors added), so a
dataset stays small and rebuilds the exact scene. Targets:

- ``robothor``: any instance of one of the 12 RoboTHOR categories present;
- ``pasture:uncommon``: any instance of an uncommon category;
- ``appearance`` / ``spatial`` / ``hidden``: one specific instance, described by attributes, by relations, or
  as being under furniture; other instances of its category are removed. The ``-distract`` variants instead add
  1-3 same-category distractors that differ in colour (appearance), in receptacle (spatial), or are out in the
  open (hidden).

The start is a traversable cell with a geodesic path of at least ``MIN_START_M`` to the success region; an
episode whose target has no reachable success region is re-drawn, so every stored episode is solvable.
"""

from __future__ import annotations

import json
import logging
import math
import os
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from agent.geometry import CameraIntrinsics, Pose2D
from agent.sim.catalog import ROBOTHOR_TARGETS, SMALL_OBJECTS, UNCOMMON_OBJECTS
from agent.sim.describe import appearance_phrase, finalize, spatial_phrase
from agent.sim.env import SimConfig, SimEnv
from agent.sim.generate import generate_scene
from agent.sim.objects import HIDDEN_SHADE, _uniform, object_dims, object_parts, sample_attributes
from agent.sim.occupancy import GeodesicField, OccupancyGrid, build_occupancy, main_component
from agent.sim.region import region_field
from agent.sim.suites import SUITES, SuiteSpec
from agent.sim.world import Instance, Scene, instance_from_dict

log = logging.getLogger(__name__)

DATASET_VERSION = 1
MIN_START_M = 1.5
EPISODE_FORMAT = "drnav.Episode/1"


@dataclass(slots=True)
class Episode:
    """One navigation episode."""

    episode_id: str
    suite: str
    split: str
    seed: int
    index: int
    episode_seed: int
    scene_seed: int
    world_priors: str
    target_ids: list[int]
    target_category: str
    description: str | None
    instance_specific: bool
    start_x_m: float
    start_y_m: float
    start_yaw_rad: float
    start_tilt_rad: float
    geodesic_m: float
    """l: geodesic distance from the start to the success region, metres."""
    max_steps: int
    width: int
    height: int
    hfov_deg: float
    success_distance_m: float
    removed_ids: list[int] = field(default_factory=list)
    added: list[dict] = field(default_factory=list)

    @property
    def start(self) -> Pose2D:
        return Pose2D(self.start_x_m, self.start_y_m, self.start_yaw_rad)

    def to_dict(self) -> dict:
        return {"format": EPISODE_FORMAT, "version": DATASET_VERSION, **asdict(self)}

    @classmethod
    def from_dict(cls, d: dict) -> Episode:
        if d.get("format") != EPISODE_FORMAT:
            raise ValueError(f"not a {EPISODE_FORMAT} document")
        d = {k: v for k, v in d.items() if k not in ("format", "version")}
        return cls(**d)

    def build_scene(self) -> Scene:
        """The episode's scene: generated from ``scene_seed`` with the stored edits applied."""
        return apply_edits(
            generate_scene(self.scene_seed, world_priors=self.world_priors), self.removed_ids, self.added
        )


def episode_env(ep: Episode, config: SimConfig | None = None) -> tuple[SimEnv, Scene]:
    """A :class:`SimEnv` at the episode's start (camera settings from the episode unless ``config`` is given)."""
    scene = ep.build_scene()
    cfg = config or SimConfig(width=ep.width, height=ep.height, hfov_deg=ep.hfov_deg)
    return SimEnv(scene, cfg, ep.start, ep.start_tilt_rad), scene


def apply_edits(scene: Scene, removed_ids: list[int], added: list[dict]) -> Scene:
    drop = set(removed_ids)
    scene.instances = [i for i in scene.instances if i.id not in drop] + [
        instance_from_dict(a) for a in added
    ]
    finalize(scene)
    return scene


def _stable_seed(*parts: object) -> int:
    return zlib.crc32("|".join(str(p) for p in parts).encode()) & 0x7FFFFFFF


def region_kwargs(
    spec_or_ep, tilt_min_deg: float = -60.0, tilt_max_deg: float = 30.0, camera_height_m: float = 0.9
) -> dict:
    w, h, hfov = spec_or_ep.width, spec_or_ep.height, spec_or_ep.hfov_deg
    vfov = math.degrees(CameraIntrinsics.from_hfov(w, h, math.radians(hfov)).vfov_rad)
    return {
        "success_distance_m": spec_or_ep.success_distance_m,
        "camera_height_m": camera_height_m,
        "vfov_deg": vfov,
        "tilt_min_deg": tilt_min_deg,
        "tilt_max_deg": tilt_max_deg,
    }


def episode_field(ep: Episode, scene: Scene, grid: OccupancyGrid) -> GeodesicField:
    """The geodesic field to the episode's success region."""
    return region_field(scene, grid, ep.target_ids, **region_kwargs(ep))


def _free_spot_on_furniture(
    rng,
    scene: Scene,
    cat: str,
    attrs: dict,
    avoid_receptacle_cats: set[str],
    avoid_receptacle_ids: set[int],
    iid: int,
) -> Instance | None:
    w, d, h = object_dims(cat, attrs)
    furn = [
        f
        for f in scene.furniture()
        if f.category not in avoid_receptacle_cats and f.id not in avoid_receptacle_ids
    ]
    for _ in range(40):
        if not furn:
            return None
        rec = furn[int(rng.integers(len(furn)))]
        surfs = [
            s
            for s in rec.surfaces
            if not s.under and s.clearance_m >= h + 0.04 and s.x1 - s.x0 >= w and s.y1 - s.y0 >= d
        ]
        if not surfs:
            continue
        s = surfs[int(rng.integers(len(surfs)))]
        x, y = _uniform(rng, s.x0, s.x1 - w), _uniform(rng, s.y0, s.y1 - d)
        rect = (x, y, x + w, y + d)
        clash = False
        for o in scene.objects():
            if o.receptacle_id == rec.id and o.support == "on":
                f = o.footprint()
                if (
                    rect[0] < f[2] + 0.02
                    and f[0] < rect[2] + 0.02
                    and rect[1] < f[3] + 0.02
                    and f[1] < rect[3] + 0.02
                ):
                    clash = True
                    break
        if clash:
            continue
        from agent.sim.catalog import PALETTE

        parts = object_parts(cat, rect, s.z_m, h, PALETTE[attrs["color"]], attrs["material"])
        return Instance(iid, cat, "object", rec.room_id, parts, attrs, receptacle_id=rec.id, support="on")
    return None


def _instance_split_target(rng, scene: Scene, split: str) -> tuple[Instance, list[int], list[dict]] | None:
    """Pick the specific target instance of an appearance / spatial / hidden split and the scene edits."""
    base = split.removesuffix("-distract")
    distract = split.endswith("-distract")
    objs = [o for o in scene.objects() if not SMALL_OBJECTS[o.category].uncommon]
    if base == "hidden":
        cands = [o for o in objs if o.hidden]
    else:
        cands = [o for o in objs if not o.hidden and o.receptacle_id >= 0]
        if base == "spatial":
            cands = [o for o in cands if any(r[0] == "near" for r in o.relations)] or cands
    if not cands:
        return None
    target = cands[int(rng.integers(len(cands)))]
    same = [o.id for o in scene.objects() if o.category == target.category and o.id != target.id]
    removed = list(same)
    added: list[dict] = []
    if distract:
        # remove the naturally present ones too, then add controlled distractors
        scene.instances = [i for i in scene.instances if i.id not in set(removed)]
        nid = max(i.id for i in scene.instances) + 1 + 1000
        rec_cat = scene.instance(target.receptacle_id).category if target.receptacle_id >= 0 else ""
        for k in range(int(rng.integers(1, 4))):
            attrs = dict(target.attributes)
            if base == "appearance":
                attrs = sample_attributes(rng, target.category, exclude_color=target.attributes["color"])
            elif base == "spatial":
                attrs = sample_attributes(rng, target.category)
            else:
                attrs = sample_attributes(rng, target.category)
            avoid_cats = {rec_cat} if base == "spatial" else set()
            inst = _free_spot_on_furniture(
                rng, scene, target.category, attrs, avoid_cats, {target.receptacle_id}, nid + k
            )
            if inst is not None:
                scene.instances.append(inst)
                added.append(asdict(inst))
        if not added:
            return None
    return target, removed, added


def make_episode(suite: str, split: str, seed: int, index: int, *, world_priors: str = "default") -> Episode:
    """The episode ``index`` of (suite, split, seed): deterministic, always solvable."""
    spec: SuiteSpec = SUITES[suite]
    if split not in spec.splits:
        raise ValueError(f"unknown split {split!r} for suite {suite}")
    ep_seed = _stable_seed(DATASET_VERSION, suite, split, seed, index, world_priors)
    rng = np.random.default_rng(ep_seed)
    for _attempt in range(40):
        scene_seed = int(rng.integers(0, 2**31 - 1))
        scene = generate_scene(scene_seed, world_priors=world_priors)
        removed: list[int] = []
        added: list[dict] = []
        description: str | None = None
        if suite == "robothor" or split == "uncommon":
            pool = ROBOTHOR_TARGETS if suite == "robothor" else UNCOMMON_OBJECTS
            present = sorted({o.category for o in scene.objects() if o.category in pool})
            if not present:
                continue
            category = present[int(rng.integers(len(present)))]
            target_ids = [o.id for o in scene.objects() if o.category == category]
            instance_specific = False
        else:
            picked = _instance_split_target(rng, scene, split)
            if picked is None:
                continue
            target, removed, added = picked
            scene = apply_edits(generate_scene(scene_seed, world_priors=world_priors), removed, added)
            target = scene.instance(target.id)
            category = target.category
            target_ids = [target.id]
            instance_specific = True
            base = split.removesuffix("-distract")
            if base == "appearance":
                description = appearance_phrase(target.attributes, category)
            else:
                description = spatial_phrase(category, target.relations)
        grid = build_occupancy(scene)
        kw = region_kwargs(spec)
        fld = region_field(scene, grid, target_ids, **kw)
        comp = main_component(grid)
        ok = comp & np.isfinite(fld.dist_m) & (fld.dist_m >= MIN_START_M)
        if not ok.any():
            ok = comp & np.isfinite(fld.dist_m) & (fld.dist_m >= 0.5)
        if not ok.any():
            continue
        ii, jj = np.nonzero(ok)
        k = int(rng.integers(ii.size))
        x, y = grid.cell_to_world(int(ii[k]), int(jj[k]))
        yaw = math.radians(30.0 * int(rng.integers(12)))
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        return Episode(
            episode_id=f"{suite}:{split}:{seed}:{index}",
            suite=suite,
            split=split,
            seed=seed,
            index=index,
            episode_seed=ep_seed,
            scene_seed=scene_seed,
            world_priors=world_priors,
            target_ids=target_ids,
            target_category=category,
            description=description,
            instance_specific=instance_specific,
            start_x_m=float(x),
            start_y_m=float(y),
            start_yaw_rad=yaw,
            start_tilt_rad=math.radians(spec.start_tilt_deg),
            geodesic_m=float(fld.dist_m[ii[k], jj[k]]),
            max_steps=spec.max_steps,
            width=spec.width,
            height=spec.height,
            hfov_deg=spec.hfov_deg,
            success_distance_m=spec.success_distance_m,
            removed_ids=removed,
            added=added,
        )
    raise RuntimeError(f"could not make a solvable episode for {suite}:{split}:{seed}:{index}")


def cache_dir() -> Path:
    """Episode cache: ``$DRNAV_CACHE_DIR`` or ``~/.cache/drnav``, plus ``episodes/v<version>``."""
    root = os.environ.get("DRNAV_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "drnav")
    return Path(root) / "episodes" / f"v{DATASET_VERSION}"


def get_episode(
    suite: str, split: str, seed: int, index: int, *, world_priors: str = "default", use_cache: bool = True
) -> Episode:
    """:func:`make_episode`, memoised as one JSON file per episode in :func:`cache_dir`."""
    path = cache_dir() / suite / split / world_priors / str(seed) / f"{index}.json"
    if use_cache and path.exists():
        try:
            return Episode.from_dict(json.loads(path.read_text()))
        except (ValueError, TypeError, KeyError, json.JSONDecodeError):
            log.warning("ignoring unreadable cached episode %s", path)
    ep = make_episode(suite, split, seed, index, world_priors=world_priors)
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".tmp{os.getpid()}")
            tmp.write_text(json.dumps(ep.to_dict()))
            os.replace(tmp, path)
        except OSError as e:  # a read-only cache is not an error
            log.warning("could not cache episode %s: %s", path, e)
    return ep


def save_dataset(path: Path, episodes: list[Episode]) -> None:
    path.write_text(
        json.dumps({"format": "drnav.EpisodeDataset/1", "episodes": [e.to_dict() for e in episodes]})
    )


def load_dataset(path: Path) -> list[Episode]:
    d = json.loads(path.read_text())
    return [Episode.from_dict(e) for e in d["episodes"]]


_ = HIDDEN_SHADE
