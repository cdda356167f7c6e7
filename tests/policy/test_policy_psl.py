"""PSL scoring on hand-computed cases, and the ESC policy's ranking on crafted maps."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from agent.geometry import Pose2D
from agent.mapping import FrontierTracker, MapConfig, SemanticMap
from agent.policy import (
    EscPolicy,
    EscWeights,
    GroundRules,
    NearestFrontierPolicy,
    PolicyInput,
    PriorProvider,
    TargetPriors,
    distance_score,
    get_policy,
    objective,
    solve,
)


def test_distance_score_matches_esc_formula():
    assert distance_score(1.6) == pytest.approx(1.0)
    assert distance_score(6.6) == pytest.approx(0.5)
    assert distance_score(11.6) == pytest.approx(0.0)
    assert distance_score(30.0) == pytest.approx(0.0)
    assert distance_score(0.5) == pytest.approx(1.11)  # below 1.6 m frontiers are dropped before scoring


def test_single_positive_rule_with_prior():
    # minimise w (b - y)^2 + w0 y^2 -> y = w b / (w + w0)
    g = GroundRules()
    g.positive(1.0, 0.8)
    assert solve(g, prior_weight=1.0) == pytest.approx(0.4)
    assert solve(g, prior_weight=0.25) == pytest.approx(0.8 / 1.25)


def test_inactive_hinge_does_not_pull_down():
    # targets 0.56 (w1), 0.72 (w2), 0.76 (w2), prior w1: the 0.56 rule is satisfied at the optimum
    g = GroundRules()
    g.positive(1.0, 0.56)
    g.positive(2.0, 0.72)
    g.positive(2.0, 0.76)
    y = solve(g, prior_weight=1.0)
    assert y == pytest.approx((2 * 0.72 + 2 * 0.76) / 5.0)
    # and it is the true minimiser of the energy
    grid = np.linspace(0, 1, 10001)
    e = [objective(g, float(t), 1.0) for t in grid]
    assert y == pytest.approx(float(grid[int(np.argmin(e))]), abs=2e-4)


def test_negative_rule_caps_the_score():
    # positive body 0.9 (w1), negative body 0.7 (w1): the negative pushes y towards 1 - 0.7 = 0.3
    g = GroundRules()
    g.positive(1.0, 0.9)
    g.negative(1.0, 0.7)
    assert solve(g, prior_weight=0.0) == pytest.approx((0.9 + 0.3) / 2.0)
    assert solve(g, prior_weight=1.0) == pytest.approx((0.9 + 0.3 + 0.0) / 3.0)


def test_no_rules_gives_zero_and_random_cases_are_minimisers():
    assert solve(GroundRules(), prior_weight=1.0) == 0.0
    rng = np.random.default_rng(0)
    grid = np.linspace(0, 1, 4001)
    for _ in range(30):
        g = GroundRules()
        for _ in range(int(rng.integers(1, 6))):
            g.positive(float(rng.uniform(0.1, 3)), float(rng.uniform(0, 1)))
        for _ in range(int(rng.integers(0, 4))):
            g.negative(float(rng.uniform(0.1, 3)), float(rng.uniform(0, 1)))
        y = solve(g, prior_weight=0.5)
        e = np.array([objective(g, float(t), 0.5) for t in grid])
        assert objective(g, y, 0.5) <= e.min() + 1e-9


def test_grounding_hand_case():
    # target near a sofa (prior 0.8, seen at 0.9) in a living room (prior 0.95, seen at 0.8), at 6.6 m
    pol = EscPolicy(
        weights=EscWeights(object=2.0, object_negative=0.5, room=1.0, room_negative=0.5, prior=1.0)
    )
    tp = TargetPriors("Television", {"LivingRoom": 0.95}, {"Sofa": 0.8})
    g = pol.ground(tp, {"Sofa": 0.9}, {"LivingRoom": 0.8}, 6.6)
    assert g.pos_b == pytest.approx([0.72, 0.76, 0.5])
    assert g.pos_w == [2.0, 1.0, 1.0]
    assert g.neg_b == pytest.approx([0.2 * 0.9, 0.05 * 0.8])
    # y: active positives 0.72 (w2) and 0.76 (w1), 0.5 satisfied; negatives inactive (thresholds 0.82, 0.96)
    y = solve(g, 1.0)
    assert y == pytest.approx((2 * 0.72 + 0.76) / 4.0)
    # an object without a prior grounds nothing; the distance rule is always there
    g2 = pol.ground(tp, {"Toilet": 1.0}, {}, 1.6)
    assert g2.pos_b == [1.0] and g2.neg_b == []


def _two_frontier_map() -> tuple[SemanticMap, list]:
    """A corridor map: robot at x=0; openings to the west (x=-2) and east (x=+5)."""
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=16.0))
    i0, _ = m.world_to_cell(0.0, -0.5)
    i1, _ = m.world_to_cell(0.0, 0.5)
    _, j0 = m.world_to_cell(-2.0, 0.0)
    _, j1 = m.world_to_cell(5.0, 0.0)
    m.explored[i0:i1, j0:j1] = True
    m.obstacle[i0 - 1, j0:j1] = True
    m.obstacle[i1, j0:j1] = True
    m.mark_dirty(np.array([0, m.shape[0] - 1]), np.array([0, m.shape[1] - 1]))
    return m, FrontierTracker(m).update()


def test_nearest_and_esc_choose_differently_with_evidence():
    m, fr = _two_frontier_map()
    assert len(fr) == 2
    inp = PolicyInput(m, fr, (0.0, 0.0), "Television")
    west = min(fr, key=lambda f: f.goal_xy_m[0])
    east = max(fr, key=lambda f: f.goal_xy_m[0])
    near = NearestFrontierPolicy().rank(inp)
    assert near[0].frontier is west and near[0].distance_m == pytest.approx(2.0, abs=0.2)
    esc = EscPolicy()
    assert esc.rank(inp)[0].frontier is west  # no evidence: distance decides
    # a sofa and a TV stand seen next to the east opening
    sofa = m.grid.add_layer("cat:Sofa", np.float32)
    i, j = m.world_to_cell(4.5, 0.3)
    sofa[i - 2 : i + 2, j - 2 : j + 2] = 0.9
    stand = m.grid.add_layer("cat:TVStand", np.float32)
    stand[i - 2 : i + 2, j + 4 : j + 8] = 0.8
    ranked = esc.rank(inp)
    assert ranked[0].frontier is east
    assert ranked[0].terms["object"] == pytest.approx(0.9)
    # the same evidence means nothing for a toothbrush-like unknown target: uniform priors, distance only
    ranked_u = EscPolicy(priors=PriorProvider()).rank(PolicyInput(m, fr, (0.0, 0.0), "Flux Capacitor"))
    assert ranked_u[0].frontier is west


def test_room_evidence_within_0_6_m_only():
    m, fr = _two_frontier_map()
    east = max(fr, key=lambda f: f.goal_xy_m[0])
    kitchen = m.grid.add_layer("room:Kitchen", np.float32)
    # kitchen floor 1.0 m beyond the east opening: outside the 0.6 m room radius
    i, j = m.world_to_cell(6.0, 0.0)
    kitchen[i - 3 : i + 3, j : j + 3] = 0.9
    inp = PolicyInput(m, fr, (0.0, 0.0), "Toaster")
    r = {s.frontier.goal_xy_m: s for s in EscPolicy().rank(inp)}
    assert r[east.goal_xy_m].terms["room"] == 0.0
    i, j = m.world_to_cell(5.3, 0.0)
    kitchen[i - 3 : i + 3, j : j + 3] = 0.9
    ranked = EscPolicy().rank(inp)
    assert ranked[0].frontier.goal_xy_m == east.goal_xy_m
    assert ranked[0].terms["room"] == pytest.approx(0.9)


def test_frontiers_nearer_than_min_distance_are_dropped_and_exclusions_apply():
    m, fr = _two_frontier_map()
    west = min(fr, key=lambda f: f.goal_xy_m[0])
    east = max(fr, key=lambda f: f.goal_xy_m[0])
    # robot at x = -1.0: the west opening is 1 m away, under ESC's 1.6 m
    ranked = EscPolicy().rank(PolicyInput(m, fr, (-1.0, 0.0), "Mug"))
    assert [s.frontier for s in ranked] == [east]
    ranked = EscPolicy().rank(PolicyInput(m, fr, (0.0, 0.0), "Mug", excluded_xy_m=[west.goal_xy_m]))
    assert [s.frontier for s in ranked] == [east]


def test_uniform_fallback_warns_once(caplog):
    prov = PriorProvider()
    with caplog.at_level(logging.WARNING, logger="agent.policy.priors"):
        a = prov.get("flux capacitor")
        b = prov.get("Flux Capacitor")
    assert a.source == "uniform" and b.source == "uniform"
    assert len([r for r in caplog.records if "uniform" in r.getMessage()]) == 1
    assert prov.get("espresso machine").source == "file"


def test_registry():
    assert get_policy("esc").name == "esc" and get_policy("nearest").name == "nearest"
    with pytest.raises(ValueError, match="unknown frontier policy"):
        get_policy("greedy")
