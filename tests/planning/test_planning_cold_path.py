"""The medial-axis planner's cold-query shortcuts give the same answers as the straightforward constructions:
lazily flood-filled components, the skeleton graph, the block representatives, the limited Dijkstra and the
batched endpoint search."""

from __future__ import annotations

import math
import os

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.sparse import csgraph

from agent.planning.grid_ops import cell_penalty, neighbour_offsets
from agent.planning.query import build_map_data
from agent.planning.skeleton import build_skeleton_graph, dijkstra_from_root, with_root
from agent.planning.skeleton_ends import LineWeights, visible_within, visible_within_each
from tests.planning.helpers import components4, costmap_from_state
from tests.planning.test_planning_properties import random_obstacle_map

EXAMPLES = int(os.environ.get("DRNAV_PLANNING_EXAMPLES", "30"))
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _map(seed: int, unknown: bool):
    cm = costmap_from_state(random_obstacle_map(seed, unknown), res_m=0.1)
    return cm, components4(cm)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), unknown=st.booleans(), pick=st.integers(0, 2**31 - 1))
def test_lazy_components_are_the_labelled_components(seed: int, unknown: bool, pick: int) -> None:
    cm, lab = _map(seed, unknown)
    cells = np.argwhere(lab > 0)
    assume(len(cells))
    md = build_map_data(cm, allow_unknown=True, lazy=True)
    assert md.labels is None
    rng = np.random.default_rng(pick)
    ids: dict[int, int] = {}
    for a in cells[rng.integers(len(cells), size=8)]:
        cell = (int(a[0]), int(a[1]))
        comp = md.component_at(cell)
        assert ids.setdefault(int(lab[cell]), comp) == comp  # one id per component, stable
        truth = lab == lab[cell]
        rows, cols = np.flatnonzero(truth.any(axis=1)), np.flatnonzero(truth.any(axis=0))
        box = md.box(comp)
        assert box == (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
        assert np.array_equal(md.component_mask(comp), truth[box])
        i0, j0 = rng.integers(0, cm.shape[0]), rng.integers(0, cm.shape[1])
        win = (slice(i0, min(cm.shape[0], i0 + 9)), slice(j0, min(cm.shape[1], j0 + 9)))
        assert np.array_equal(md.in_component(comp, *win), truth[win])
    blocked = np.argwhere(lab == 0)
    if len(blocked):
        assert md.component_at(tuple(blocked[0])) == 0


def _reference_graph(
    cm, comp_mask, box, mask, clear, cost_weight: float, clearance_weight: float, ref: float
):
    """Dense (n, n) edge weights by a per-pair loop: 8-neighbours, a diagonal only when one of its two
    edge-adjacent cells is in the component, length times the mean of the two cells' penalties."""
    nodes = np.argwhere(mask)
    index = {tuple(c): k for k, c in enumerate(nodes)}
    pen = cell_penalty(cm.cost[box][mask], cost_weight, 4.0)
    if clearance_weight > 0:
        pen = pen * (1.0 + clearance_weight * np.maximum(0.0, 1.0 - clear[mask] / ref))
    dense = np.zeros((len(nodes), len(nodes)))
    for a, (i, j) in enumerate(nodes):
        for di, dj, step in neighbour_offsets(both_ways=True):
            b = index.get((i + di, j + dj))
            if b is None:
                continue
            if di and dj and not (comp_mask[i + di, j] or comp_mask[i, j + dj]):
                continue
            dense[a, b] = step * cm.res_m * 0.5 * (pen[a] + pen[b])
    return dense


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), unknown=st.booleans(), clearance_weight=st.sampled_from([0.0, 1.0]))
def test_skeleton_graph_matches_a_per_edge_construction(
    seed: int, unknown: bool, clearance_weight: float
) -> None:
    cm, lab = _map(seed, unknown)
    cells = np.argwhere(lab > 0)
    assume(len(cells))
    md = build_map_data(cm, allow_unknown=True, lazy=True)
    comp = md.component_at(tuple(cells[len(cells) // 2]))
    sg = build_skeleton_graph(cm, md, comp, 1.0, 4.0, clearance_weight, 2.5)
    box = md.box(comp)
    assert np.array_equal(sg.node_ij, np.argwhere(sg.mask) + [box[0].start, box[1].start])
    ref = _reference_graph(
        cm, md.component_mask(comp), box, sg.mask, sg.clearance_m, 1.0, clearance_weight, 2.5
    )
    got = sg.graph.toarray()
    assert np.array_equal(got > 0, ref > 0)
    assert np.allclose(got, ref, rtol=1e-12, atol=0)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), frac=st.floats(0.0, 1.2), pick=st.integers(0, 2**31 - 1))
def test_limited_dijkstra_is_exact_inside_its_limit(seed: int, frac: float, pick: int) -> None:
    """What the first-limit search relies on: every node settled within the limit has its true distance."""
    cm, lab = _map(seed, False)
    cells = np.argwhere(lab > 0)
    assume(len(cells))
    md = build_map_data(cm, allow_unknown=True, lazy=True)
    sg = build_skeleton_graph(cm, md, md.component_at(tuple(cells[0])), 1.0, 4.0, 1.0, 2.5)
    n = len(sg.node_ij)
    assume(n > 2)
    rng = np.random.default_rng(pick)
    exits = rng.choice(n, size=min(n, 3), replace=False)
    g = with_root(sg, exits, rng.uniform(0, 1, len(exits)))
    full = csgraph.dijkstra(g, directed=True, indices=n)
    finite = full[np.isfinite(full)]
    limit = frac * float(finite.max())
    tree = dijkstra_from_root(g, limit, sg.total_weight)
    inside = full <= tree.limit
    assert np.array_equal(tree.dist[inside], full[inside])
    assert np.isinf(tree.dist[~inside]).all()


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), pick=st.integers(0, 2**31 - 1), stride=st.sampled_from([1, 3, 8]))
def test_block_representatives_near_a_point_match_brute_force(seed: int, pick: int, stride: int) -> None:
    cm, lab = _map(seed, True)
    cells = np.argwhere(lab > 0)
    assume(len(cells))
    md = build_map_data(cm, allow_unknown=True, lazy=True)
    sg = build_skeleton_graph(cm, md, md.component_at(tuple(cells[0])), 1.0, 4.0)
    assume(len(sg.node_ij))
    rng = np.random.default_rng(pick)
    blocks = [tuple(b) for b in sg.node_ij // stride]
    first: dict[tuple, int] = {}
    for k, b in enumerate(blocks):
        first.setdefault(b, k)  # nodes are in raster order: the first seen is the block's first node
    reps = np.array(sorted(first.values()))
    box = sg.box
    for _ in range(10):
        p = rng.uniform(-5, [cm.shape[1] + 5, cm.shape[0] + 5])
        radius = float(rng.uniform(0, 30))
        r = math.ceil(radius)
        pi, pj = math.floor(p[1]), math.floor(p[0])
        ij = sg.node_ij[reps]
        in_win = (
            (ij[:, 0] >= max(box[0].start, pi - r))
            & (ij[:, 0] < min(box[0].stop, pi + r + 1))
            & (ij[:, 1] >= max(box[1].start, pj - r))
            & (ij[:, 1] < min(box[1].stop, pj + r + 1))
        )
        d2 = ((sg.node_uv[reps] - p) ** 2).sum(axis=1)
        expect = reps[in_win & (d2 <= radius**2)]
        assert np.array_equal(sg.nodes_near(p, radius, stride), expect)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), unknown=st.booleans(), pick=st.integers(0, 2**31 - 1))
def test_batched_endpoint_search_equals_one_search_per_point(seed: int, unknown: bool, pick: int) -> None:
    """Bit for bit: the batch shares one rasterisation, but each point's lines are costed at its own width."""
    cm, lab = _map(seed, unknown)
    cells = np.argwhere(lab > 0)
    assume(len(cells))
    md = build_map_data(cm, allow_unknown=True, lazy=True)
    comp = md.component_at(tuple(cells[0]))
    sg = build_skeleton_graph(cm, md, comp, 1.0, 4.0, 1.0, 2.5)
    assume(len(sg.node_ij))
    rng = np.random.default_rng(pick)
    own = np.argwhere(md.component_mask(comp)) + [md.box(comp)[0].start, md.box(comp)[1].start]
    pts = [own[k][::-1] + rng.uniform(0, 1, 2) for k in rng.integers(len(own), size=3)]
    lw = LineWeights(1.0, 4.0, 1.0, 2.5, 1.3)
    batch = visible_within_each(cm, md.trav, sg, None, pts, 30.0, 32, lw, 8)
    for p, (nodes, cost) in zip(pts, batch, strict=True):
        alone_nodes, alone_cost = visible_within(cm, md.trav, sg, None, p, 30.0, 32, lw, 8)
        assert np.array_equal(nodes, alone_nodes) and np.array_equal(cost, alone_cost)
