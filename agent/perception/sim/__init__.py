"""Simulated perception backends: they read a Frame's instance ids and visible metadata only."""

from agent.perception.sim.initiator import OracleInitiator, SimInitiator
from agent.perception.sim.validator import NoneValidator, SimValidator
from agent.perception.sim_config import (
    LOOKALIKE_TABLE,
    PROFILES,
    NoneValidatorConfig,
    OracleInitiatorConfig,
    PerceptionProfile,
    SimInitiatorConfig,
    SimValidatorConfig,
    lookalikes,
    profile,
)

__all__ = [
    "LOOKALIKE_TABLE",
    "PROFILES",
    "NoneValidator",
    "NoneValidatorConfig",
    "OracleInitiator",
    "OracleInitiatorConfig",
    "PerceptionProfile",
    "SimInitiator",
    "SimInitiatorConfig",
    "SimValidator",
    "SimValidatorConfig",
    "lookalikes",
    "profile",
]
