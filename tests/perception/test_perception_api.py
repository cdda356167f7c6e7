"""The public API is what the contract says, and importing it pulls in neither the simulator nor torch."""

from __future__ import annotations

import subprocess
import sys

import agent.perception as perception
import agent.perception.sim as perception_sim


def test_exports_match_all() -> None:
    for mod in (perception, perception_sim):
        assert sorted(mod.__all__) == sorted(set(mod.__all__))
        for name in mod.__all__:
            assert hasattr(mod, name), f"{mod.__name__} lacks {name}"
    contract = {
        "TargetSpec",
        "Prompts",
        "Detection",
        "Verdict",
        "VerdictKind",
        "get_initiator",
        "get_validator",
        "DoublyRight",
        "DoublyRightConfig",
        "PerceptionStep",
        "PROFILES",
    }
    assert contract <= set(perception.__all__)
    assert set(perception.initiator_names()) == {"sim", "oracle", "grounding-dino", "owlv2"}
    assert set(perception.validator_names()) == {"sim", "none", "instructblip", "blip2"}


def test_import_is_light() -> None:
    code = "import sys, agent.perception; print('agent.sim' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.split() == ["False", "False"]
