"""A Doubly Right step becomes valid Detections / Verdicts messages that survive the real wire codec."""

from __future__ import annotations

import cv2
import numpy as np

from agent.perception import PROFILES, DoublyRight, Prompts, TargetSpec, get_initiator, get_validator
from agent.perception.wire import detections_message, verdict_messages
from tests.perception.synth import Obj, make_frame


def test_step_round_trips_through_the_wire_codec() -> None:
    from transport import codec

    frame = make_frame(
        [Obj(1, "Cup", (60, 100), (10, 50), depth_m=1.0), Obj(2, "Mug", (60, 100), (100, 140))]
    )
    init = get_initiator(
        "sim", **{**PROFILES["perfect"].initiator, "lookalike_rate": 1.0, "score_spread": 0.0}
    )
    dr = DoublyRight(init, get_validator("sim", **PROFILES["perfect"].validator))
    step = dr.process(frame, Prompts(TargetSpec("Mug"), rooms=["Kitchen", "Bedroom"]))
    assert step.confirmed is not None and step.rejected
    det_msg = detections_message(step, frame_id=7, image_width=160, image_height=120, mission_id="m1")
    back = codec.decode(codec.encode(det_msg))
    assert back.frame_id == 7 and {d.kind for d in back.detections} == {"target", "room"}
    target = next(d for d in back.detections if d.det_id == step.confirmed.det_id)
    assert target.world_xyz_m is not None and target.box_xyxy_px == list(step.confirmed.box_xyxy)
    verdicts = [codec.decode(codec.encode(m)) for m in verdict_messages(step, frame_id=7, mission_id="m1")]
    assert [v.verdict for v in verdicts] == [v.kind.value for v in step.verdicts] == ["disagree", "agree"]
    assert verdicts[-1].det_id == step.confirmed.det_id and "confirmed" in verdicts[-1].reason
    crop = cv2.imdecode(np.frombuffer(verdicts[0].crop_jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert crop is not None and crop.shape[0] > 30
    assert all(v.crop_jpeg is None for v in verdict_messages(step, frame_id=7, keep_crops=False))
