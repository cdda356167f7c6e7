"""Prompt phrases for the open-vocabulary detectors, and turning per-query phrase scores into Detections."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from agent.perception.hf.loading import nms_xyxy
from agent.perception.imaging import clip_box
from agent.perception.types import Detection, DetectionKind, Prompts, category_phrase


@dataclass(frozen=True, slots=True)
class Phrase:
    text: str
    """What the model is prompted with, e.g. ``"alarm clock"``."""
    label: str
    """What a detection is labelled, e.g. ``"AlarmClock"``."""
    kind: DetectionKind


def prompt_phrases(prompts: Prompts, target_text: str = "category") -> list[Phrase]:
    """Target first, then other objects, then rooms; duplicates dropped."""
    target = prompts.target
    t_text = target.description if (target_text == "description" and target.description) else target.phrase()
    out = [Phrase(t_text.lower().strip().rstrip("."), target.category, "target")]
    seen = {target.category}
    for obj in prompts.objects:
        if obj not in seen:
            seen.add(obj)
            out.append(Phrase(category_phrase(obj), obj, "object"))
    for room in prompts.rooms:
        if room not in seen:
            seen.add(room)
            out.append(Phrase(category_phrase(room), room, "room"))
    return out


def cxcywh_to_xyxy(cxcywh: np.ndarray, scale_x: float, scale_y: float) -> np.ndarray:
    """Normalised (cx, cy, w, h) boxes, shape (N, 4), to pixel xyxy boxes scaled by the given pixel extents."""
    cx, cy, bw, bh = (cxcywh[:, k] for k in range(4))
    return np.stack(
        [(cx - bw / 2) * scale_x, (cy - bh / 2) * scale_y, (cx + bw / 2) * scale_x, (cy + bh / 2) * scale_y],
        axis=1,
    )


def thresholds_for(prompts: Prompts, threshold: float, room_threshold: float) -> tuple[float, float]:
    """The (object, room) score thresholds for one call: a caller's lowered threshold (reassessment) applies
    to rooms too, but never raises the room threshold above its configured value."""
    if prompts.threshold is None:
        return threshold, room_threshold
    return prompts.threshold, min(room_threshold, prompts.threshold)


def detections_from_scores(
    phrase_scores: np.ndarray,
    boxes_xyxy: np.ndarray,
    phrases: list[Phrase],
    *,
    threshold: float,
    room_threshold: float,
    nms_iou: float,
    max_detections: int,
    width: int,
    height: int,
    next_id: int,
) -> list[Detection]:
    """Each query takes its best phrase; objects are kept above ``threshold`` after per-label NMS, and each
    room keeps only its best query above ``room_threshold`` (a room is a property of the whole view)."""
    if phrase_scores.size == 0:
        return []
    best = phrase_scores.argmax(axis=1)
    score = phrase_scores.max(axis=1)
    out: list[Detection] = []
    for p_idx, ph in enumerate(phrases):
        sel = np.flatnonzero(
            (best == p_idx) & (score >= (room_threshold if ph.kind == "room" else threshold))
        )
        if sel.size == 0:
            continue
        if ph.kind == "room":
            keep = [int(sel[np.argmax(score[sel])])]
        else:
            keep = [int(sel[k]) for k in nms_xyxy(boxes_xyxy[sel], score[sel], nms_iou)]
        for q in keep:
            box = clip_box(boxes_xyxy[q], width, height)
            if box[2] - box[0] <= 0.0 or box[3] - box[1] <= 0.0:
                continue
            out.append(Detection(next_id + len(out) + 1, ph.label, round(float(score[q]), 4), box, ph.kind))
    out.sort(key=lambda d: -d.score)
    return out[:max_detections]


class DetectorThresholds(Protocol):
    threshold: float
    room_threshold: float
    nms_iou: float
    max_detections: int


def detections_for_prompts(
    phrase_scores: np.ndarray,
    boxes_xyxy: np.ndarray,
    phrases: list[Phrase],
    prompts: Prompts,
    cfg: DetectorThresholds,
    *,
    width: int,
    height: int,
    next_id: int,
) -> list[Detection]:
    """:func:`detections_from_scores` with a detector config's thresholds (lowered by the prompts if asked)."""
    thr, room_thr = thresholds_for(prompts, cfg.threshold, cfg.room_threshold)
    return detections_from_scores(
        phrase_scores,
        boxes_xyxy,
        phrases,
        threshold=thr,
        room_threshold=room_thr,
        nms_iou=cfg.nms_iou,
        max_detections=cfg.max_detections,
        width=width,
        height=height,
        next_id=next_id,
    )
