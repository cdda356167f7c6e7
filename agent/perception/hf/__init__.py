"""transformers-based backends (import torch and transformers; built only through the registry)."""

from agent.perception.hf.grounding_dino import GroundingDinoInitiator, GroundingDinoInitiatorConfig
from agent.perception.hf.owlv2 import Owlv2Initiator, Owlv2InitiatorConfig
from agent.perception.hf.vqa import (
    Blip2Validator,
    Blip2ValidatorConfig,
    InstructBlipValidator,
    VqaValidatorConfig,
)

__all__ = [
    "Blip2Validator",
    "Blip2ValidatorConfig",
    "GroundingDinoInitiator",
    "GroundingDinoInitiatorConfig",
    "InstructBlipValidator",
    "Owlv2Initiator",
    "Owlv2InitiatorConfig",
    "VqaValidatorConfig",
]
