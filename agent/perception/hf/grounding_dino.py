"""``grounding-dino`` initiator: GroundingDINO, MM-GroundingDINO and LLMDet checkpoints via transformers.

GLIP (the paper's initiator) has no build installable on current Python; GroundingDINO is its successor with
the same phrase-grounding formulation, prompted the same way: ``"mug. tv remote. kitchen."``. Each query's
score for a phrase is the max over that phrase's token logits (sigmoid), computed here from the token spans
between separator tokens rather than from the processor's decoded text labels, which can be noisy.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from agent.perception.hf.loading import load_model_and_processor, to_device, to_pil
from agent.perception.hf.phrases import Phrase, cxcywh_to_xyxy, detections_for_prompts, prompt_phrases
from agent.perception.imaging import LatencyLog, rgb_of
from agent.perception.registry import BackendLoadError
from agent.perception.types import Detection, Prompts

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class GroundingDinoInitiatorConfig:
    model_path: str = ""
    """Local checkpoint directory (config.json, weights, processor files). Required."""
    device: str = "auto"
    """``auto`` (CUDA if present), ``cpu``, ``cuda``, ``cuda:1``..."""
    dtype: str = "auto"
    """``auto`` (fp16 on GPU, fp32 on CPU), ``float32``, ``float16``, ``bfloat16``."""
    threshold: float = 0.35
    """Box score threshold for targets and objects: GroundingDINO's customary box threshold."""
    room_threshold: float = 0.3
    """Score threshold for room phrases, whose grounding is diffuse and scores lower."""
    nms_iou: float = 0.5
    """Per-label non-maximum suppression IoU (GroundingDINO's own post-processing has none)."""
    max_detections: int = 50
    """At most this many detections per call, best first."""
    target_text: Literal["category", "description"] = "category"
    """Prompt the target by its category phrase, or by the full description (attributes, relations)."""


class GroundingDinoInitiator:
    name = "grounding-dino"
    Config = GroundingDinoInitiatorConfig

    def __init__(self, config: GroundingDinoInitiatorConfig) -> None:
        from transformers import AutoModelForZeroShotObjectDetection

        self.config = config
        self.threshold = config.threshold
        self.model, self.processor, self.device, self.dtype = load_model_and_processor(
            self.name, config.model_path, AutoModelForZeroShotObjectDetection, config.device, config.dtype
        )
        tok = self.processor.tokenizer
        seps = {tok.cls_token_id, tok.sep_token_id, tok.pad_token_id}
        for t in (".", "?"):
            tid = tok.convert_tokens_to_ids(t)
            if tid is None or tid == tok.unk_token_id:
                raise BackendLoadError(
                    f"{self.name}: the tokenizer in {config.model_path} has no {t!r} token"
                )
            seps.add(tid)
        self._separators = {s for s in seps if s is not None}
        self._latency = LatencyLog()
        self._next_id = 0

    def latency_ms(self) -> list[float]:
        return self._latency.values()

    def phrase_spans(self, input_ids: list[int], n_phrases: int) -> list[list[int]]:
        """Token positions of each phrase: the runs between separator tokens ([CLS], [SEP], '.', '?')."""
        spans: list[list[int]] = []
        cur: list[int] = []
        for pos, tid in enumerate(input_ids):
            if tid in self._separators:
                if cur:
                    spans.append(cur)
                cur = []
            else:
                cur.append(pos)
        if cur:
            spans.append(cur)
        if len(spans) < n_phrases:
            log.warning("%s: prompt truncated, %d of %d phrases scored", self.name, len(spans), n_phrases)
        return spans[:n_phrases]

    def detect(self, image: Any, prompts: Prompts) -> list[Detection]:
        rgb = rgb_of(image)
        with self._latency.timed():
            return self._detect(rgb, prompts)

    def _detect(self, rgb: np.ndarray, prompts: Prompts) -> list[Detection]:
        import torch

        c = self.config
        h, w = rgb.shape[:2]
        phrases: list[Phrase] = prompt_phrases(prompts, c.target_text)
        text = " ".join(p.text + "." for p in phrases)
        inputs = self.processor(images=to_pil(rgb), text=text, return_tensors="pt")
        inputs = to_device(inputs, self.device, self.dtype)
        with torch.inference_mode():
            out = self.model(**inputs)
        probs = out.logits[0].float().sigmoid().cpu().numpy()  # (queries, text tokens)
        spans = self.phrase_spans(inputs["input_ids"][0].tolist(), len(phrases))
        phrases = phrases[: len(spans)]
        scores = (
            np.stack([probs[:, s].max(axis=1) for s in spans], axis=1) if spans else np.zeros((len(probs), 0))
        )
        boxes = cxcywh_to_xyxy(out.pred_boxes[0].float().cpu().numpy(), w, h)
        dets = detections_for_prompts(
            scores, boxes, phrases, prompts, c, width=w, height=h, next_id=self._next_id
        )
        self._next_id = max([d.det_id for d in dets], default=self._next_id)
        return dets
