"""PerceptionStep -> the transport's ``Detections`` and ``Verdicts`` messages, so an operator sees why the
robot acted. Kept out of ``agent.perception``'s re-exports: importing ``transport`` starts no session but
does import zenoh, which pure perception users need not pay for.
"""

from __future__ import annotations

from agent.perception.types import Detection, PerceptionStep
from transport import messages

_MAX_TEXT = messages.MAX_TEXT
_MAX_LABEL = messages.MAX_LABEL


def _clip_text(s: str, n: int = _MAX_TEXT) -> str:
    return s if len(s) <= n else s[: n - 1] + "\u2026"


def detection_item(det: Detection) -> messages.DetectionItem:
    return messages.DetectionItem(
        det_id=det.det_id,
        label=_clip_text(det.label, _MAX_LABEL),
        score=min(max(float(det.score), 0.0), 1.0),
        box_xyxy_px=[float(v) for v in det.box_xyxy],
        kind=det.kind,
        world_xyz_m=list(det.world_xyz_m) if det.world_xyz_m is not None else None,
    )


def detections_message(
    step: PerceptionStep, *, frame_id: int, image_width: int, image_height: int, mission_id: str | None = None
) -> messages.Detections:
    """All proposals of the frame (every pass), deduplicated by ``det_id``."""
    seen: dict[int, Detection] = {}
    for d in step.detections:
        seen.setdefault(d.det_id, d)
    return messages.Detections(
        mission_id=mission_id,
        frame_id=frame_id,
        image_width=image_width,
        image_height=image_height,
        detections=[detection_item(d) for d in list(seen.values())[: messages.MAX_LIST]],
    )


def verdict_messages(
    step: PerceptionStep, *, frame_id: int, mission_id: str | None = None, keep_crops: bool = True
) -> list[messages.Verdicts]:
    """One ``Verdicts`` message per validator answer, in order; the last one carries the frame's decision
    (confirmed / rejected / reassessment) in its reason."""
    out = []
    for i, v in enumerate(step.verdicts):
        reason = v.reason
        if i == len(step.verdicts) - 1:
            if step.confirmed is not None:
                reason += f" -> confirmed #{step.confirmed.det_id}"
            elif step.reassess:
                reason += f" -> reassess: {step.reassess_reason}"
        out.append(
            messages.Verdicts(
                mission_id=mission_id,
                frame_id=frame_id,
                det_id=v.detection.det_id if v.detection is not None else None,
                verdict=v.kind.value,
                p_yes=min(max(float(v.p_yes), 0.0), 1.0),
                question=_clip_text(v.question),
                answer=_clip_text(v.answer),
                reason=_clip_text(reason),
                crop_jpeg=v.crop_jpeg if keep_crops else None,
            )
        )
    return out
