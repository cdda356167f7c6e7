"""The navigator's narrow-margin fallback: a gap the conservative lethal band closes is still passable."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agent.control.bench_methods import check_options
from agent.control.cli import add_arguments, nav_config
from agent.control.nav_types import NavConfig, NavGoal, StepInfo
from agent.control.path_follow import PathFollower, densify
from agent.geometry import Pose2D
from agent.mapping import MapConfig, SemanticMap
from agent.planning import get_planner
from tests.control._methods import nav_method

GAP_M = 0.5
"""Door width: open to a 0.18 m lethal band (two cells left at 5 cm), closed by the default 0.22 m one."""


def _wall_with_gap() -> SemanticMap:
    """A wall across x = 2 m over the whole map, with one gap of GAP_M centred on y = 0; all explored."""
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=8.0))
    xs, ys = m.grid.cell_to_world(*np.mgrid[0 : m.shape[0], 0 : m.shape[1]])
    m.explored[:] = True
    m.obstacle[(np.abs(xs - 2.0) < 0.05) & (np.abs(ys) > GAP_M / 2)] = True
    m.mark_visited(Pose2D(0.0, 0.0, 0.0))
    return m


def _plan(config: NavConfig) -> PathFollower:
    f = PathFollower(get_planner("fmm"), config)
    m = _wall_with_gap()
    f.reset(m.shape)
    f.plan(m, NavGoal("frontier", (3.5, 0.0), 0.3), Pose2D(0.0, 0.0, 0.0), 0, StepInfo())
    return f


def test_without_the_fallback_the_gap_is_closed() -> None:
    f = _plan(NavConfig())
    assert not f.ok and f.fallback_plans == 0


def test_the_fallback_plans_through_the_gap_and_only_when_needed() -> None:
    f = _plan(NavConfig(fallback_lethal_radius_m=0.18))
    assert f.ok and f.fallback_plans == 1
    dense = densify(f.path, 0.02)
    at_wall = dense[np.abs(dense[:, 0] - 2.0) < 0.1]
    assert len(at_wall) and np.abs(at_wall[:, 1]).max() < GAP_M / 2  # through the gap, not around anything
    assert f.path[-1, 0] > 3.0
    # a plan that the wide margin allows never uses the narrow one
    m = SemanticMap(Pose2D(0.0, 0.0, 0.0), MapConfig(initial_size_m=8.0))
    m.explored[:] = True
    m.mark_visited(Pose2D(0.0, 0.0, 0.0))
    g = PathFollower(get_planner("fmm"), NavConfig(fallback_lethal_radius_m=0.18))
    g.reset(m.shape)
    g.plan(m, NavGoal("frontier", (3.5, 0.0), 0.3), Pose2D(0.0, 0.0, 0.0), 0, StepInfo())
    assert g.ok and g.fallback_plans == 0


def test_the_bench_option_is_checked_and_reaches_the_navigator() -> None:
    assert nav_method(fallback_lethal_radius_m="0.18").nav.config.fallback_lethal_radius_m == 0.18
    for bad in ("0.3", "0", "wide"):
        with pytest.raises(ValueError, match="fallback_lethal_radius_m"):
            nav_method(fallback_lethal_radius_m=bad)


def test_drnav_agent_takes_the_option_and_refuses_a_bad_value() -> None:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    on = nav_config(parser.parse_args(["--robot", "r0", "--sim", "--fallback-lethal-radius", "0.18"]))
    assert on.fallback_lethal_radius_m == 0.18
    assert nav_config(parser.parse_args(["--robot", "r0", "--sim"])).fallback_lethal_radius_m is None
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "drnav_cli",
            "agent",
            "--sim",
            "--robot",
            "r0",
            "--fallback-lethal-radius",
            "0.3",
        ],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--fallback-lethal-radius" in r.stderr, (
        r.stderr
    )


def test_the_pursuit_budget_option_is_checked_and_reaches_the_navigator() -> None:
    assert nav_method(candidate_pursuit_steps="200").nav.config.candidate_pursuit_steps == 200
    assert nav_method().nav.config.candidate_pursuit_steps == 80
    for bad in ("0", "-5", "many"):
        with pytest.raises(ValueError, match="candidate_pursuit_steps"):
            check_options({"candidate_pursuit_steps": bad}, perception="initiator", initiator="sim")
