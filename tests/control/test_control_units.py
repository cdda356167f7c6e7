"""Stepping geometry and the confirmation rules of target candidates."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.control import (
    CandidateSet,
    ConfirmConfig,
    StepConfig,
    follow,
    short_term_goal,
    tilt_toward,
    turn_toward,
)
from agent.geometry import Pose2D
from agent.sim.frame import Action
from tests.control._methods import nav_method

CFG = StepConfig()


def test_short_term_goal_follows_the_path_around_a_corner():
    # an L: east 0.3 m, then north 2 m. Straight-line lookahead would cut the corner.
    path = np.array([[0.0, 0.0], [0.3, 0.0], [0.3, 2.0]])
    x, y = short_term_goal(path, Pose2D(0.0, 0.0, 0.0), 0.5)
    assert (x, y) == (0.3, 0.2) or (abs(x - 0.3) < 1e-9 and abs(y - 0.2) < 1e-9)
    # from halfway along the first segment, the projection (not the nearest vertex) is where we are
    x, y = short_term_goal(path, Pose2D(0.2, 0.01, 0.0), 0.5)
    assert abs(x - 0.3) < 1e-9 and abs(y - 0.4) < 1e-9
    assert short_term_goal(np.zeros((0, 2)), Pose2D(0, 0, 0), 0.5) is None


def test_follow_turns_then_moves():
    path = np.array([[0.0, 0.0], [0.0, 2.0]])  # due north
    assert follow(path, Pose2D(0.0, 0.0, 0.0), CFG) is Action.ROTATE_LEFT
    assert follow(path, Pose2D(0.0, 0.0, math.pi), CFG) is Action.ROTATE_RIGHT
    assert follow(path, Pose2D(0.0, 0.0, math.pi / 2 + 0.2), CFG) is Action.MOVE_AHEAD
    assert follow(np.array([[0.0, 0.0], [0.05, 0.0]]), Pose2D(0.0, 0.0, 0.0), CFG) is None
    assert turn_toward(Pose2D(0, 0, 0), (1.0, -1.0), CFG) is Action.ROTATE_RIGHT


def test_tilt_toward_steps_and_clamps():
    d30 = math.radians(30)
    assert tilt_toward(-d30, 0.0, CFG) is Action.LOOK_UP
    assert tilt_toward(0.0, math.radians(-50), CFG) is Action.LOOK_DOWN
    assert tilt_toward(-2 * d30, math.radians(-89), CFG) is None  # clamped at -60
    assert tilt_toward(0.0, math.radians(10), CFG) is None


def test_consistent_rule_needs_three_detections_at_one_place():
    cs = CandidateSet(ConfirmConfig(rule="consistent", consistent_hits=3))
    a = cs.observe((1.0, 1.0), 0.5, 0.6, 1)
    cs.observe((3.0, 1.0), 0.5, 0.6, 2)  # elsewhere: another candidate
    assert not a.confirmed and len(cs.items) == 2
    cs.observe((1.1, 1.0), 0.5, 0.7, 3)
    assert not a.confirmed
    cs.observe((1.0, 0.9), 0.5, 0.7, 4)
    assert a.confirmed and a.hits == 3
    assert cs.best_goal((0.0, 0.0), 5.0) is a


def test_validator_and_multiview_rules():
    v = CandidateSet(ConfirmConfig(rule="validator"))
    c = v.observe((1.0, 1.0), 0.5, 0.6, 1)
    v.review(c, False, 0.2, Pose2D(0, 0, 0))
    assert not c.confirmed
    v.review(c, True, 0.8, Pose2D(0, 0, 0))
    assert c.confirmed

    mv = CandidateSet(ConfirmConfig(rule="multiview", min_views=2, fused_p_yes=0.9))
    c = mv.observe((1.0, 1.0), 0.5, 0.6, 1)
    mv.review(c, True, 0.8, Pose2D(0, 0, 0))
    mv.review(c, True, 0.8, Pose2D(0.1, 0, 0.1))  # the same viewpoint again: not a second view
    assert not c.confirmed and len(c.agree_views) == 1
    mv.review(c, True, 0.8, Pose2D(0.0, 0.8, 0.0))  # 0.8 m away: a second viewpoint
    assert c.confirmed
    # fused p_yes confirms without a second viewpoint when the mean is high enough
    f = CandidateSet(ConfirmConfig(rule="multiview", min_views=2, fused_p_yes=0.6))
    c = f.observe((1.0, 1.0), 0.5, 0.6, 1)
    f.review(c, False, 0.55, Pose2D(0, 0, 0))
    f.review(c, True, 0.75, Pose2D(0, 0, 0))
    assert c.confirmed
    f.drop(c, "test")
    assert not c.confirmed and f.best_goal((0.0, 0.0), 5.0) is None


def test_a_pursued_confirmed_candidate_keeps_the_goal_within_the_switch_margin():
    cs = CandidateSet(ConfirmConfig(rule="single"))
    cup = cs.observe((2.4, 6.5), 0.9, 0.8, 1)  # two confirmed candidates 6.5 m apart, in different rooms
    mug = cs.observe((0.6, 0.1), 0.5, 0.8, 2)
    assert cup.confirmed and mug.confirmed
    between = (1.2, 3.6)  # the cup is 3.0 m away, the mug 3.6 m
    # by default the nearest wins, whichever was being pursued: as the path winds, the goal flips
    assert cs.best_goal(between, 5.0) is cup
    assert cs.best_goal(between, 5.0, current=mug) is cup
    # with a margin the pursued one stays the goal until another is clearly nearer
    assert cs.best_goal(between, 5.0, current=mug, switch_margin_m=1.5) is mug
    assert cs.best_goal((2.0, 5.8), 5.0, current=mug, switch_margin_m=1.5) is cup  # 0.8 m against 5.8 m
    assert cs.best_goal(between, 5.0, current=None, switch_margin_m=1.5) is cup
    cs.drop(mug, "test")  # a dropped one is no longer held on to
    assert cs.best_goal(between, 5.0, current=mug, switch_margin_m=1.5) is cup


def test_the_switch_margin_option_is_checked_and_reaches_the_navigator():
    assert nav_method(candidate_switch_margin_m="1.5").nav.config.candidate_switch_margin_m == 1.5
    assert nav_method().nav.config.candidate_switch_margin_m is None
    for bad in ("-1", "50", "far"):
        with pytest.raises(ValueError, match="candidate_switch_margin_m"):
            nav_method(candidate_switch_margin_m=bad)
