"""Loading transformers checkpoints from a local directory, offline, with clear errors.

Nothing is downloaded at run time: ``from_pretrained(path, local_files_only=True)``. A user fetches weights
beforehand, e.g. ``huggingface-cli download IDEA-Research/grounding-dino-tiny --local-dir models/gdino-t``.
Every failure becomes one ``BackendLoadError`` that names the backend, the path and what was missing.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from agent.perception.registry import BackendLoadError

log = logging.getLogger(__name__)

WEIGHT_FILES = (
    "model.safetensors",
    "model.safetensors.index.json",
    "pytorch_model.bin",
    "pytorch_model.bin.index.json",
)
PROCESSOR_FILES = ("preprocessor_config.json", "processor_config.json")


def check_model_dir(backend: str, model_path: str) -> Path:
    """The directory, after checking it holds a config, weights and a processor config."""
    if not model_path:
        raise BackendLoadError(
            f"{backend}: model_path is required: a local directory with config.json, weights and the "
            "processor "
            "files (fetch one with `huggingface-cli download REPO --local-dir DIR`)"
        )
    path = Path(model_path).expanduser()
    if not path.is_dir():
        raise BackendLoadError(f"{backend}: model directory {path} does not exist")
    missing = []
    if not (path / "config.json").is_file():
        missing.append("config.json")
    if not any((path / f).is_file() for f in WEIGHT_FILES):
        missing.append("weights (" + " or ".join(WEIGHT_FILES[::2]) + ")")
    if not any((path / f).is_file() for f in PROCESSOR_FILES):
        missing.append("processor config (" + " or ".join(PROCESSOR_FILES) + ")")
    if missing:
        raise BackendLoadError(f"{backend}: model directory {path} is missing {', '.join(missing)}")
    return path


def resolve_device_dtype(backend: str, device: str, dtype: str) -> tuple[Any, Any]:
    """``auto`` device is CUDA when present, else CPU; ``auto`` dtype is fp16 on CUDA, fp32 on CPU."""
    import torch

    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise BackendLoadError(f"{backend}: device {device!r} requested but CUDA is not available")
    dev = torch.device(device)
    if dtype == "auto":
        dt = torch.float16 if dev.type == "cuda" else torch.float32
    else:
        dt = getattr(torch, dtype, None)
        if not isinstance(dt, torch.dtype):
            raise BackendLoadError(f"{backend}: unknown dtype {dtype!r} (auto, float32, float16, bfloat16)")
    return dev, dt


def load_model_and_processor(
    backend: str, model_path: str, auto_model: Any, device: str, dtype: str
) -> tuple:
    """``(model, processor, torch_device, torch_dtype)``, the model in eval mode on the device."""
    from transformers import AutoProcessor

    path = check_model_dir(backend, model_path)
    dev, dt = resolve_device_dtype(backend, device, dtype)
    try:
        processor = AutoProcessor.from_pretrained(str(path), local_files_only=True)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise BackendLoadError(f"{backend}: could not load the processor from {path}: {e}") from e
    try:
        model = auto_model.from_pretrained(str(path), local_files_only=True, dtype=dt)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as e:
        raise BackendLoadError(f"{backend}: could not load the model from {path}: {e}") from e
    model.to(dev).eval()
    log.info("%s: loaded %s from %s on %s (%s)", backend, type(model).__name__, path, dev, dt)
    return model, processor, dev, dt


def to_device(inputs: Any, device: Any, dtype: Any) -> dict[str, Any]:
    """A processor's tensors on ``device``; floating-point ones also cast to the model's ``dtype``."""
    return {k: (v.to(device, dtype) if v.is_floating_point() else v.to(device)) for k, v in inputs.items()}


def to_pil(rgb: np.ndarray) -> Any:
    from PIL import Image

    return Image.fromarray(rgb, mode=None)


def nms_xyxy(boxes: np.ndarray, scores: np.ndarray, iou_max: float) -> list[int]:
    """Greedy non-maximum suppression; indices kept, best first (torchvision is not available here)."""
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    areas = np.clip(boxes[:, 2] - boxes[:, 0], 0, None) * np.clip(boxes[:, 3] - boxes[:, 1], 0, None)
    while order.size:
        i = int(order[0])
        keep.append(i)
        rest = order[1:]
        ix = np.clip(
            np.minimum(boxes[i, 2], boxes[rest, 2]) - np.maximum(boxes[i, 0], boxes[rest, 0]), 0, None
        )
        iy = np.clip(
            np.minimum(boxes[i, 3], boxes[rest, 3]) - np.maximum(boxes[i, 1], boxes[rest, 1]), 0, None
        )
        inter = ix * iy
        iou = inter / np.maximum(areas[i] + areas[rest] - inter, 1e-9)
        order = rest[iou <= iou_max]
    return keep
