"""Backend registries: initiators and validators chosen by name, each with one typed config dataclass.

Backends are registered as ``"module:Class"`` strings so that choosing ``sim`` never imports torch or
transformers; the hf backends import them only when built. Each backend class has a ``Config`` dataclass
attribute and is constructed as ``Class(Config(**config))``. Config values may also be strings (from the
command line's ``--method-opt k=v``); they are converted to the field's type.

Errors: an unknown backend name or config key raises ``ValueError`` listing what is valid; a model that
cannot be loaded raises ``BackendLoadError`` naming the path and what was missing.
"""

from __future__ import annotations

import dataclasses
import importlib
import types
import typing
from typing import Any

from agent.perception.types import Initiator, Validator


class BackendLoadError(RuntimeError):
    """A backend's model could not be loaded (the message names the path and what was missing)."""


_INITIATORS: dict[str, str] = {
    "sim": "agent.perception.sim.initiator:SimInitiator",
    "oracle": "agent.perception.sim.initiator:OracleInitiator",
    "grounding-dino": "agent.perception.hf.grounding_dino:GroundingDinoInitiator",
    "owlv2": "agent.perception.hf.owlv2:Owlv2Initiator",
}
_VALIDATORS: dict[str, str] = {
    "sim": "agent.perception.sim.validator:SimValidator",
    "none": "agent.perception.sim.validator:NoneValidator",
    "instructblip": "agent.perception.hf.vqa:InstructBlipValidator",
    "blip2": "agent.perception.hf.vqa:Blip2Validator",
}


def initiator_names() -> list[str]:
    return sorted(_INITIATORS)


def validator_names() -> list[str]:
    return sorted(_VALIDATORS)


def register_initiator(name: str, target: str) -> None:
    """Register an initiator class given as ``"module:Class"``."""
    _INITIATORS[name] = target


def register_validator(name: str, target: str) -> None:
    """Register a validator class given as ``"module:Class"``."""
    _VALIDATORS[name] = target


def _resolve(table: dict[str, str], kind: str, name: str) -> type:
    if name not in table:
        raise ValueError(f"unknown {kind} {name!r}; choose one of {', '.join(sorted(table))}")
    module, attr = table[name].split(":")
    return getattr(importlib.import_module(module), attr)


def _coerce(value: Any, tp: Any, key: str) -> Any:
    if not isinstance(value, str):
        return value
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value.lower() in ("none", "null", "") and len(args) < len(typing.get_args(tp)):
            return None
        tp = args[0] if len(args) == 1 else str
    if typing.get_origin(tp) is typing.Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ValueError(f"config {key}={value!r}: expected one of {allowed}")
        return value
    try:
        if tp is bool:
            if value.lower() in ("1", "true", "yes", "on"):
                return True
            if value.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(value)
        if tp in (int, float, str):
            return tp(value)
    except ValueError:
        raise ValueError(f"config {key}={value!r}: expected {getattr(tp, '__name__', tp)}") from None
    return value


def build_config(config_cls: type, config: dict[str, Any]) -> Any:
    """Instantiate ``config_cls`` from ``config``, converting strings; unknown keys raise ``ValueError``."""
    fields = {f.name: f for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(config) - set(fields))
    if unknown:
        raise ValueError(
            f"{config_cls.__name__}: unknown option(s) {', '.join(unknown)}; "
            f"valid: {', '.join(sorted(fields))}"
        )
    hints = typing.get_type_hints(config_cls)
    return config_cls(**{k: _coerce(v, hints[k], k) for k, v in config.items()})


def check_backend_config(kind: str, name: str, config: dict[str, Any]) -> None:
    """ValueError for an unknown backend or a setting its config refuses (``kind``: initiator or validator);
    nothing is loaded (the backend's module is imported to read its config)."""
    table = {"initiator": _INITIATORS, "validator": _VALIDATORS}[kind]
    build_config(_resolve(table, kind, name).Config, config)


def get_initiator(name: str, **config: Any) -> Initiator:
    """Build the initiator registered as ``name`` (``sim``, ``oracle``, ``grounding-dino``, ``owlv2``)."""
    cls = _resolve(_INITIATORS, "initiator", name)
    return cls(build_config(cls.Config, config))


def get_validator(name: str, **config: Any) -> Validator:
    """Build the validator registered as ``name`` (``sim``, ``none``, ``instructblip``, ``blip2``)."""
    cls = _resolve(_VALIDATORS, "validator", name)
    return cls(build_config(cls.Config, config))
