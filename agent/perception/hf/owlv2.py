"""``owlv2`` initiator: OWLv2 via transformers.

OWLv2 pads every image to a square (bottom and right) before resizing, so its normalised boxes are relative
to the padded square: they are scaled by the longer side and then clipped to the real image.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.perception.hf.loading import load_model_and_processor, to_device, to_pil
from agent.perception.hf.phrases import cxcywh_to_xyxy, detections_for_prompts, prompt_phrases
from agent.perception.imaging import LatencyLog, rgb_of
from agent.perception.types import Detection, Prompts


@dataclass(frozen=True, slots=True)
class Owlv2InitiatorConfig:
    model_path: str = ""
    """Local checkpoint directory (config.json, weights, processor files). Required."""
    device: str = "auto"
    """``auto`` (CUDA if present), ``cpu``, ``cuda``..."""
    dtype: str = "auto"
    """``auto`` (fp16 on GPU, fp32 on CPU), ``float32``, ``float16``, ``bfloat16``."""
    threshold: float = 0.1
    """Score threshold: OWLv2's sigmoid scores run lower than GroundingDINO's (0.1 is its common choice)."""
    room_threshold: float = 0.1
    """Score threshold for room phrases."""
    nms_iou: float = 0.3
    """Per-label non-maximum suppression IoU: OWL emits many overlapping boxes."""
    max_detections: int = 50
    """At most this many detections per call, best first."""
    query_template: str = "a photo of a {}"
    """Text query per phrase; CLIP-style templates help OWL's text encoder."""


class Owlv2Initiator:
    name = "owlv2"
    Config = Owlv2InitiatorConfig

    def __init__(self, config: Owlv2InitiatorConfig) -> None:
        from transformers import AutoModelForZeroShotObjectDetection

        self.config = config
        self.threshold = config.threshold
        self.model, self.processor, self.device, self.dtype = load_model_and_processor(
            self.name, config.model_path, AutoModelForZeroShotObjectDetection, config.device, config.dtype
        )
        self._latency = LatencyLog()
        self._next_id = 0

    def latency_ms(self) -> list[float]:
        return self._latency.values()

    def detect(self, image: Any, prompts: Prompts) -> list[Detection]:
        rgb = rgb_of(image)
        with self._latency.timed():
            return self._detect(rgb, prompts)

    def _detect(self, rgb: np.ndarray, prompts: Prompts) -> list[Detection]:
        import torch

        c = self.config
        h, w = rgb.shape[:2]
        phrases = prompt_phrases(prompts)
        queries = [c.query_template.format(p.text) for p in phrases]
        # pad every query to the text model's length, as OWLv2 was trained (queries differ in length)
        n_text = int(self.model.config.text_config.max_position_embeddings)
        inputs = self.processor(
            text=[queries],
            images=to_pil(rgb),
            return_tensors="pt",
            padding="max_length",
            truncation=True,
            max_length=n_text,
        )
        inputs = to_device(inputs, self.device, self.dtype)
        with torch.inference_mode():
            out = self.model(**inputs)
        scores = out.logits[0].float().sigmoid().cpu().numpy()  # (queries, phrases)
        side = float(max(h, w))  # boxes are relative to the padded square
        boxes = cxcywh_to_xyxy(out.pred_boxes[0].float().cpu().numpy(), side, side)
        dets = detections_for_prompts(
            scores, boxes, phrases, prompts, c, width=w, height=h, next_id=self._next_id
        )
        self._next_id = max([d.det_id for d in dets], default=self._next_id)
        return dets
