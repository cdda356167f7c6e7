"""Property tests: invariants that hold for any seed or any numbers."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from agent.sim import Scene, generate_scene
from agent.sim.metrics import soft_spl, spl, wilson_interval


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(min_value=0, max_value=2**31 - 2), shuffled=st.booleans())
def test_any_seed_gives_a_valid_scene_that_round_trips(seed, shuffled):
    s = generate_scene(seed, world_priors="shuffled" if shuffled else "default")
    assert Scene.from_json(s.to_json()).to_json() == s.to_json()
    for o in s.objects():
        x0, y0, x1, y1 = o.footprint()
        room = s.rooms[o.room_id]
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        assert room.x0 <= cx <= room.x1 and room.y0 <= cy <= room.y1  # an object is in the room it claims


@given(
    success=st.booleans(),
    l_m=st.floats(min_value=0.01, max_value=50),
    p_m=st.floats(min_value=0, max_value=200),
    dtg_m=st.floats(min_value=0, max_value=60),
)
def test_spl_and_soft_spl_are_in_0_1_and_spl_needs_success(success, l_m, p_m, dtg_m):
    v = spl(success, l_m, p_m)
    assert 0.0 <= v <= 1.0 and (success or v == 0.0)
    assert 0.0 <= soft_spl(l_m, p_m, dtg_m) <= 1.0


@given(n=st.integers(min_value=1, max_value=2000), data=st.data())
def test_wilson_interval_contains_the_estimate(n, data):
    k = data.draw(st.integers(min_value=0, max_value=n))
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n + 1e-12 and k / n - 1e-12 <= hi <= 1.0
