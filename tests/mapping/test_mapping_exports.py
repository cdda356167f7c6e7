"""The navigation packages export exactly what their ``__all__`` says."""

from __future__ import annotations

import importlib

import pytest


@pytest.mark.parametrize("pkg", ["agent.mapping", "agent.policy", "agent.control"])
def test_all_names_exist_and_are_public(pkg):
    mod = importlib.import_module(pkg)
    assert len(set(mod.__all__)) == len(mod.__all__), "duplicate names in __all__"
    for name in mod.__all__:
        assert hasattr(mod, name), f"{pkg}.{name} is in __all__ but missing"
        assert not name.startswith("_")
