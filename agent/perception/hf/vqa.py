"""``instructblip`` and ``blip2`` validators: yes/no questions to a VQA model about the proposal.

The proposal is shown either cropped (with a margin) or drawn as a box on the frame, and the model is asked
e.g. "Is there a small red mug in the highlighted region? Answer yes or no.". Without a proposal it is asked
about the whole frame, which is how a missed target is noticed.

p_yes = sigmoid(logsumexp(yes-token logits) - logsumexp(no-token logits)) from ONE forward pass: the logits of
the first answer token (last prompt position for decoder-only language models; the decoder-start position for
encoder-decoder ones). Only answer words that are a single token are used. The generated answer is kept for
the log (``Verdict.answer``) but does not decide the verdict.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from agent.perception.hf.loading import load_model_and_processor, to_device, to_pil
from agent.perception.imaging import LatencyLog, crop_rgb, draw_box, encode_jpeg, rgb_of
from agent.perception.registry import BackendLoadError
from agent.perception.types import Detection, TargetSpec, Verdict, VerdictKind


@dataclass(frozen=True, slots=True)
class VqaValidatorConfig:
    model_path: str = ""
    """Local checkpoint directory (config.json, weights, processor and tokenizer files). Required."""
    device: str = "auto"
    """``auto`` (CUDA if present), ``cpu``, ``cuda``..."""
    dtype: str = "auto"
    """``auto`` (fp16 on GPU, fp32 on CPU), ``float32``, ``float16``, ``bfloat16``."""
    visual_prompt: Literal["crop", "box"] = "crop"
    """Show a crop around the proposal (sharper for small objects) or the frame with the box drawn."""
    crop_margin_frac: float = 0.15
    """Context added on each side of the crop, as a fraction of the box size."""
    agree_threshold: float = 0.5
    """p_yes at or above which a proposal is confirmed."""
    missed_threshold: float = 0.5
    """Frame-level p_yes at or above which the target counts as present but missed."""
    prompt_template: str = "{question}"
    """How the question is wrapped for the language model (BLIP-2 uses "Question: {question} Answer:")."""
    yes_words: str = "yes,Yes"
    """Comma-separated answer words counted as yes (single-token ones only)."""
    no_words: str = "no,No"
    """Comma-separated answer words counted as no (single-token ones only)."""
    generate_answer: bool = True
    """Also generate the free-text answer for the log (a second, greedy pass)."""
    max_new_tokens: int = 3
    """Length of the generated answer."""


def single_token_ids(tokenizer: Any, words: list[str]) -> list[int]:
    """Token ids of the words (and their space-prefixed forms) that encode to exactly one token."""
    ids: list[int] = []
    for w in words:
        for form in (w, " " + w):
            enc = tokenizer(form, add_special_tokens=False).input_ids
            if len(enc) == 1 and enc[0] != tokenizer.unk_token_id and enc[0] not in ids:
                ids.append(int(enc[0]))
    return ids


class _VqaValidator:
    name = "vqa"
    Config = VqaValidatorConfig

    def __init__(self, config: VqaValidatorConfig) -> None:
        from transformers import AutoModelForImageTextToText

        self.config = config
        self.model, self.processor, self.device, self.dtype = load_model_and_processor(
            self.name, config.model_path, AutoModelForImageTextToText, config.device, config.dtype
        )
        self.decoder_only = bool(getattr(self.model.config, "use_decoder_only_language_model", False))
        tok = self.processor.tokenizer
        self.yes_ids = single_token_ids(tok, [w.strip() for w in config.yes_words.split(",") if w.strip()])
        self.no_ids = single_token_ids(tok, [w.strip() for w in config.no_words.split(",") if w.strip()])
        for what, ids in (("yes", self.yes_ids), ("no", self.no_ids)):
            if not ids:
                raise BackendLoadError(
                    f"{self.name}: the tokenizer in {config.model_path} encodes none of the {what} words "
                    f"({getattr(config, what + '_words')}) as a single token"
                )
        self._latency = LatencyLog()

    def latency_ms(self) -> list[float]:
        return self._latency.values()

    def _inputs(self, rgb: np.ndarray, question: str) -> dict[str, Any]:
        text = self.config.prompt_template.format(question=question)
        inputs = self.processor(images=to_pil(rgb), text=text, return_tensors="pt")
        return to_device(inputs, self.device, self.dtype)

    def first_token_logits(self, inputs: dict[str, Any]) -> Any:
        """Float32 logits over the vocabulary for the first answer token (one forward pass)."""
        import torch

        with torch.inference_mode():
            if self.decoder_only:
                out = self.model(**inputs)
                return out.logits[0, -1].float()
            start = self.model.config.text_config.decoder_start_token_id
            dec = torch.tensor([[start]], device=self.device)
            out = self.model(**inputs, decoder_input_ids=dec)
            return out.logits[0, 0].float()

    def p_yes_from_logits(self, logits: Any) -> float:
        import torch

        margin = torch.logsumexp(logits[self.yes_ids], 0) - torch.logsumexp(logits[self.no_ids], 0)
        return float(torch.sigmoid(margin))

    def ask(self, rgb: np.ndarray, question: str) -> tuple[float, str]:
        """(p_yes, generated answer) for a question about ``rgb``."""
        import torch

        inputs = self._inputs(rgb, question)
        p_yes = self.p_yes_from_logits(self.first_token_logits(inputs))
        answer = ""
        if self.config.generate_answer:
            with torch.inference_mode():
                seq = self.model.generate(
                    **inputs, max_new_tokens=self.config.max_new_tokens, do_sample=False
                )
            new = seq[0]
            n_prompt = inputs["input_ids"].shape[1]
            if (
                self.decoder_only
                and new.shape[0] >= n_prompt
                and bool((new[:n_prompt] == inputs["input_ids"][0]).all())
            ):
                new = new[n_prompt:]  # decoder-only generate returns prompt + new tokens
            answer = self.processor.tokenizer.decode(new, skip_special_tokens=True).strip()
        return p_yes, answer

    def review(self, image: Any, goal: TargetSpec, detections: list[Detection]) -> Verdict:
        rgb = rgb_of(image)
        with self._latency.timed():
            v = self._review(rgb, goal, detections)
        return dataclasses.replace(v, latency_ms=self._latency.last_ms)

    def _review(self, rgb: np.ndarray, goal: TargetSpec, detections: list[Detection]) -> Verdict:
        c = self.config
        targets = [d for d in detections if d.kind == "target"]
        det = max(targets, key=lambda d: d.score) if targets else None
        phrase = goal.question_phrase()
        if det is None:
            question = f"Is there a {phrase} in the image? Answer yes or no."
            shown = rgb
        elif c.visual_prompt == "box":
            question = f"Is there a {phrase} in the highlighted region? Answer yes or no."
            shown = draw_box(rgb, det.box_xyxy)
        else:
            question = f"Is there a {phrase} in the image? Answer yes or no."
            shown = crop_rgb(rgb, det.box_xyxy, c.crop_margin_frac)
        p_yes, answer = self.ask(shown, question)
        if det is None:
            missed = p_yes >= c.missed_threshold
            kind = VerdictKind.MISSED if missed else VerdictKind.NONE
            reason = f"frame review p_yes={p_yes:.2f}: " + (
                "target present but not proposed" if missed else "no target"
            )
        else:
            agree = p_yes >= c.agree_threshold
            kind = VerdictKind.AGREE if agree else VerdictKind.DISAGREE
            reason = f"{c.visual_prompt} review p_yes={p_yes:.2f}: " + (
                "agrees" if agree else "does not confirm"
            )
        return Verdict(kind, round(p_yes, 6), question, answer, det, reason, encode_jpeg(shown))


class InstructBlipValidator(_VqaValidator):
    """InstructBLIP (Flan-T5 or Vicuna/LLaMA language model), the paper's validator."""

    name = "instructblip"


@dataclass(frozen=True, slots=True)
class Blip2ValidatorConfig(VqaValidatorConfig):
    prompt_template: str = "Question: {question} Answer:"
    """BLIP-2's VQA prompt format."""


class Blip2Validator(_VqaValidator):
    """BLIP-2 (OPT or Flan-T5 language model)."""

    name = "blip2"
    Config = Blip2ValidatorConfig
