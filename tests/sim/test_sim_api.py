"""The public API is what contracts.md names, and ``__all__`` tells the truth."""

from __future__ import annotations

import agent.bench
import agent.sim


def test_contract_imports():
    from agent.bench import EpisodeTask, Method, MethodContext, register_method  # noqa: F401
    from agent.sim import Action, Frame, InstanceMeta, Scene, SimConfig, SimEnv, generate_scene  # noqa: F401

    assert [a.name for a in Action] == [
        "MOVE_AHEAD",
        "ROTATE_LEFT",
        "ROTATE_RIGHT",
        "LOOK_UP",
        "LOOK_DOWN",
        "STOP",
    ]


def test_all_lists_exactly_the_public_names():
    for mod in (agent.sim, agent.bench):
        for name in mod.__all__:
            assert hasattr(mod, name), name
        public = {n for n in vars(mod) if not n.startswith("_")}
        # submodules appear as attributes once imported; everything else public must be in __all__
        extra = {n for n in public - set(mod.__all__) if not isinstance(getattr(mod, n), type(agent))}
        assert not extra, extra
