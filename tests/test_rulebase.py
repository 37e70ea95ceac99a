"""Property-based tests of the rule base: memberships, match sets and specialisation.

Every property is checked on uniform grids of 1-3 dimensions and on hierarchical rule bases
grown by random sequences of ``split_rule`` (both split modes), against slow, obvious numpy
references written here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sb3_hfql.learning.expansion import (
    BSPLINE,
    REPLACE,
    SPLIT_ACTION,
    SPLIT_ALL,
    SPLIT_WIDEST,
    make_growth,
    split_rule,
)
from sb3_hfql.learning.kernels import (
    N_RULE_STATS,
    Learner,
    act_one,
    blended_values,
    find_match_set,
    make_workspace,
    seed_state,
    state_value,
)
from sb3_hfql.policies import FuzzyQPolicy
from sb3_hfql.rulebase.geometry import (
    CRISP,
    N_NODES,
    N_RULES,
    UNIT,
    RuleBaseLayout,
    initial_arrays,
)
from sb3_hfql.rulebase.index import index_reference, make_rulebase
from sb3_hfql.rulebase.match import match_set, memberships_reference, to_lattice
from tests.growing import split_picked_rule

FAST = settings(
    deadline=None,
    max_examples=80,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
# The four slowest properties (each grows rule bases and checks values at many points): fewer
# examples, to keep the test command inside CI's time limit.
SLOW = settings(FAST, max_examples=50)

# --- building rule bases ---------------------------------------------------------------------


@dataclass
class Built:
    layout: RuleBaseLayout
    rulebase: object
    learner: Learner
    ws: object
    centres: np.ndarray
    max_rules: int
    geometry: int = BSPLINE


def build(
    membership, grid, max_rules, n_actions=3, low=None, high=None, action_dim=1, seed=0, geometry=BSPLINE
) -> Built:
    layout = RuleBaseLayout(membership, tuple(grid), max_rules)
    d = layout.n_dims
    low = np.zeros(d) if low is None else np.asarray(low, dtype=np.float64)
    high = layout.lattice_high() / UNIT if high is None else np.asarray(high, dtype=np.float64)
    rulebase = make_rulebase(layout.kind, low, high, layout.lattice_high(), initial_arrays(layout))
    capacity = layout.node_capacity
    learner = Learner(
        np.zeros((capacity, n_actions)),
        np.zeros((capacity, n_actions, 3)),
        np.zeros((capacity, n_actions)),
        np.zeros((capacity, N_RULE_STATS)),
        seed_state(seed),
    )
    ws = make_workspace(1, d, capacity, layout.child_capacity, n_actions, False)
    centres = np.random.default_rng(seed).uniform(-1.0, 1.0, (n_actions, action_dim))
    budget = layout.n_roots if max_rules is None else int(max_rules)
    return Built(layout, rulebase, learner, ws, centres, budget, geometry)


def split(b: Built, node: int, mode: int, max_rules: int) -> bool:
    """split_rule with these settings and b's geometry, on b's own scratch space."""
    growth = make_growth(split_mode=mode, geometry=b.geometry, max_rules=max_rules)
    return bool(split_rule(b.rulebase, b.learner, node, growth, b.ws))


def snapshot(b: Built) -> dict[str, np.ndarray]:
    state = {f"rb.{k}": np.array(v, copy=True) for k, v in b.rulebase._asdict().items() if k != "kind"}
    state.update({f"learner.{k}": np.array(v, copy=True) for k, v in b.learner._asdict().items()})
    return state


def assert_unchanged(before: dict, b: Built) -> None:
    after = snapshot(b)
    for key, value in before.items():
        np.testing.assert_array_equal(after[key], value, err_msg=key)


def alive_rules(b: Built) -> np.ndarray:
    n = int(b.rulebase.counts[N_NODES])
    return np.flatnonzero(b.rulebase.alive[:n] == 1)


def observation(b: Built, fractions) -> np.ndarray:
    rb = b.rulebase
    return rb.obs_low + np.asarray(fractions, dtype=np.float64) * (rb.obs_high - rb.obs_low)


# --- slow, obvious references ----------------------------------------------------------------


def naive_memberships(x: np.ndarray, b: Built) -> np.ndarray:
    """mu_i(x) = w_i * prod_k S_ik(x_k) for every node (0 unless a rule), one loop at a time."""
    rb = b.rulebase
    lattice_high = rb.lattice_high
    x = np.clip(x, rb.obs_low, rb.obs_high)  # outside points are clipped onto the edge
    t = (x - rb.obs_low) * (lattice_high / (rb.obs_high - rb.obs_low))
    t = np.minimum(t, lattice_high)
    n_nodes = int(rb.counts[N_NODES])
    mu = np.zeros(n_nodes)
    for i in range(n_nodes):
        if rb.alive[i] != 1:
            continue
        value = rb.weight[i]
        for k in range(t.shape[0]):
            c, w = rb.centre[i, k], rb.width[i, k]
            if rb.kind == CRISP:  # half-open cells; the top edge belongs to the last cell
                on_top = t[k] >= lattice_high[k] and c + w == lattice_high[k]
                value *= 1.0 if (c - w <= t[k] < c + w) or on_top else 0.0
            else:
                value *= max(0.0, 1.0 - abs(t[k] - c) / w)
        mu[i] = value
    return mu


def reference_values(x: np.ndarray, b: Built):
    """Blended Q(x, j) for every j, V(x) of eq. 5, and the greedy centre-of-sums action."""
    mu = naive_memberships(x, b)
    weights = mu / mu.sum()
    q = b.learner.q[: mu.shape[0]]
    greedy = np.argmax(q, axis=1)
    return weights @ q, weights @ q.max(axis=1), weights @ b.centres[greedy]


def kernel_match(x: np.ndarray, b: Built):
    """(rules, raw mu) from the descent of match.match_set."""
    ws, rb = b.ws, b.rulebase
    rules, mu = np.full(rb.centre.shape[0], -1, dtype=np.int64), np.zeros(rb.centre.shape[0])
    to_lattice(x, rb, ws.t)
    ws.stamp_value[0] += 1
    count = match_set(ws.t, rb, ws.stamp, ws.stamp_value[0], ws.stack, rules, mu)
    return rules[:count], mu[:count]


def assert_matches_reference(rules, mu, reference) -> None:
    """The same rules with the same mu, up to round-off.

    The descent computes a root's activation from t's fraction of its cell, exact where the
    brute-force 1 - |t - c| / w rounds a mu of 1e-300 to 0: such rules may differ.
    """
    assert (mu > 0.0).all(), "a rule with zero activation in the match set"
    assert len(set(rules.tolist())) == rules.shape[0], "a rule counted twice"
    dense = np.zeros_like(reference)
    dense[rules] = mu
    np.testing.assert_allclose(dense, reference, rtol=0, atol=1e-15)
    assert (dense[reference > 0] > 0).all(), "a rule active by brute force is missing"
    assert (mu[reference[rules] == 0] < 1e-15).all()


def kernel_values(x: np.ndarray, b: Built):
    ws, q = b.ws, b.learner.q
    rules, mu = np.zeros(q.shape[0], dtype=np.int64), np.zeros(q.shape[0])
    count = find_match_set(x, b.rulebase, ws, rules, mu)
    blended = np.zeros(q.shape[1])
    blended_values(q, rules, mu, count, blended)
    value = state_value(q, rules, mu, count, False)
    box_action = np.zeros(b.centres.shape[1])
    act_one(x, b.rulebase, b.learner, ws, 0, 0.0, 0.0, b.centres, False, box_action)
    discrete_action = np.zeros(1)
    act_one(x, b.rulebase, b.learner, ws, 0, 0.0, 0.0, b.centres, True, discrete_action)
    return blended, value, box_action, int(discrete_action[0])


def most_active_rule(b: Built, fractions) -> int:
    return int(np.argmax(memberships_reference(observation(b, fractions), b.rulebase)))


# --- strategies --------------------------------------------------------------------------------

fraction = st.one_of(
    st.floats(0.0, 1.0, allow_nan=False),
    st.integers(0, 64).map(lambda k: k / 64.0),  # grid nodes, cell edges, half and quarter points
)


@st.composite
def cases(
    draw, memberships=("triangular", "crisp"), hierarchical=None, max_splits=16, geometries=(BSPLINE, REPLACE)
):
    membership = draw(st.sampled_from(memberships))
    d = draw(st.integers(1, 3))
    smallest = 2 if membership == "triangular" else 1
    grid = tuple(draw(st.integers(smallest, {1: 5, 2: 4, 3: 3}[d])) for _ in range(d))
    is_hierarchical = draw(st.booleans()) if hierarchical is None else hierarchical
    n_roots = int(np.prod(grid))
    max_rules = n_roots + draw(st.integers(0, 40)) if is_hierarchical else None
    if draw(st.booleans()):  # bounds that map exactly onto the lattice: dyadic points hit edges
        low = high = None
    else:
        low = np.array([draw(st.floats(-10.0, 10.0)) for _ in range(d)])
        high = low + np.array([draw(st.floats(0.1, 20.0)) for _ in range(d)])
    n_actions = draw(st.integers(1, 4))
    action_dim = draw(st.integers(1, 2))
    seed = draw(st.integers(0, 2**32 - 1))
    pick = st.one_of(
        st.integers(0, 10**6),  # the k-th alive rule
        st.lists(fraction, min_size=d, max_size=d),  # the most active rule at a point: neighbours
    )
    splits = (
        draw(
            st.lists(
                st.tuples(st.sampled_from([SPLIT_ALL, SPLIT_WIDEST, SPLIT_ACTION]), pick), max_size=max_splits
            )
        )
        if is_hierarchical
        else []
    )
    points = draw(st.lists(st.lists(fraction, min_size=d, max_size=d), min_size=1, max_size=4))
    integer_q = draw(st.booleans())  # small integers: many ties between actions and rules
    geometry = draw(st.sampled_from(geometries))
    b = build(membership, grid, max_rules, n_actions, low, high, action_dim, seed, geometry)
    return b, splits, points, integer_q, np.random.default_rng(seed)


def randomise_q(b: Built, integer_q: bool, rng) -> None:
    q = b.learner.q
    q[:] = rng.integers(-2, 3, q.shape) if integer_q else rng.normal(0.0, 3.0, q.shape)


def choose(b: Built, pick) -> int:
    if isinstance(pick, int):
        rules = alive_rules(b)
        return int(rules[pick % rules.shape[0]])
    return most_active_rule(b, pick)


def grow(case, each_state=None, each_split=None):
    """Apply the case's splits; call back on every state and around every split."""
    b, splits, points, integer_q, rng = case
    if each_state:
        each_state(b, points)
    for mode, pick in splits:
        randomise_q(b, integer_q, rng)
        node = choose(b, pick)
        before = snapshot(b)
        context = each_split(b, node, points, "before") if each_split else None
        done = split(b, node, mode, b.max_rules)
        if not done:
            assert_unchanged(before, b)
        elif each_split:
            each_split(b, node, points, context)
        assert_invariants(b)
        if each_state:
            each_state(b, points)
    return b


def assert_invariants(b: Built) -> None:
    rb = b.rulebase
    n_nodes = int(rb.counts[N_NODES])
    assert int(rb.counts[N_RULES]) <= b.max_rules
    assert int(rb.counts[N_RULES]) == int((rb.alive[:n_nodes] == 1).sum())
    assert n_nodes <= rb.centre.shape[0]
    assert (rb.alive[n_nodes:] == 0).all()
    assert duplicate_supports(b) == 0, "two rules share a support"
    assert_index_matches_reference(b)


def duplicate_supports(b: Built) -> int:
    """Alive rules whose support (centre and width on every dimension) another alive rule has too."""
    rules = alive_rules(b)
    supports = np.concatenate([b.rulebase.centre[rules], b.rulebase.width[rules]], axis=1)
    return int(rules.shape[0] - np.unique(supports, axis=0).shape[0])


def assert_index_matches_reference(b: Built) -> None:
    """The cell-to-candidates index lists, per cell and in node order, the rules meeting it."""
    rb = b.rulebase
    if rb.cell_rules.shape[0] <= 1:  # a uniform rule base has no index
        assert rb.index_valid[0] == 0
        return
    assert rb.index_valid[0] == 1
    for cell, expected in enumerate(index_reference(rb)):
        listed = rb.cell_rules[rb.cell_start[cell] : rb.cell_start[cell + 1]].tolist()
        assert listed == expected, f"cell {cell}"


# --- memberships -----------------------------------------------------------------------------


@FAST
@given(cases())
def test_memberships_non_negative_and_partition_of_unity(case):
    def check(b, points):
        for fractions in points:
            x = observation(b, fractions)
            mu = naive_memberships(x, b)
            np.testing.assert_allclose(memberships_reference(x, b.rulebase), mu, rtol=0, atol=1e-12)
            assert (mu >= 0.0).all()
            if b.rulebase.kind == CRISP:
                assert sorted(mu[mu > 0].tolist()) == [1.0]
            elif b.geometry == BSPLINE:
                assert abs(mu.sum() - 1.0) < 1e-12
            else:  # unit-weight children overlap their coarse neighbours: no hole, no unity
                assert mu.sum() > 0.0

    grow(case, each_state=check)


@SLOW
@given(cases(), st.data())
def test_points_outside_the_bounds_activate_the_edge_rules(case, data):
    def check(b, points):
        for fractions in points:
            outside = [
                data.draw(st.one_of(st.just(f), st.floats(-3.0, -1e-9), st.floats(1.0 + 1e-9, 4.0)))
                for f in fractions
            ]
            x_out = observation(b, outside)
            x_clip = np.clip(x_out, b.rulebase.obs_low, b.rulebase.obs_high)
            mu_clip = naive_memberships(x_clip, b)
            np.testing.assert_allclose(memberships_reference(x_out, b.rulebase), mu_clip, atol=1e-12)
            rules, mu = kernel_match(x_out, b)
            dense = np.zeros_like(mu_clip)
            dense[rules] = mu
            np.testing.assert_allclose(dense, mu_clip, atol=1e-12)

    grow(case, each_state=check)


# --- match sets -------------------------------------------------------------------------------


@FAST
@given(cases())
def test_match_set_equals_brute_force(case):
    def check(b, points):
        for fractions in points:
            x = observation(b, fractions)
            rules, mu = kernel_match(x, b)
            assert (mu > 0.0).all(), "a rule with zero activation in the match set"
            assert len(set(rules.tolist())) == rules.shape[0], "a rule counted twice"
            assert_matches_reference(rules, mu, memberships_reference(x, b.rulebase))
            if b.rulebase.kind == CRISP:
                assert rules.shape[0] == 1 and mu[0] == 1.0
            # find_match_set normalises the same set
            found, normalised = (
                np.zeros_like(rules, shape=b.layout.node_capacity),
                np.zeros(b.layout.node_capacity),
            )
            count = find_match_set(x, b.rulebase, b.ws, found, normalised)
            assert sorted(found[:count].tolist()) == sorted(rules.tolist())
            np.testing.assert_allclose(normalised[:count], mu / mu.sum(), rtol=1e-12)

    grow(case, each_state=check)


# --- specialisation ----------------------------------------------------------------------------


def _assert_same_values(before, after, kernel_after):
    q0, v0, a0 = before
    q1, v1, a1 = after
    np.testing.assert_allclose(q1, q0, rtol=0, atol=1e-9, err_msg="blended Q(x, j) changed")
    assert abs(v1 - v0) < 1e-9, "V(x) of eq. 5 changed"
    np.testing.assert_allclose(a1, a0, rtol=0, atol=1e-9, err_msg="greedy blended action changed")
    qk, vk, ak, jk = kernel_after
    np.testing.assert_allclose(qk, q1, atol=1e-9)
    assert abs(vk - v1) < 1e-9
    np.testing.assert_allclose(ak, a1, atol=1e-9)
    # the discrete greedy action (argmax of blended Q) is still a greedy action of the old Q
    assert q0[jk] >= q0.max() - 1e-9


def _points_around(b: Built, node: int, points) -> list[np.ndarray]:
    """The case's points plus points inside the support of the rule being split."""
    xs = [observation(b, f) for f in points]
    rb = b.rulebase
    centre_obs = rb.obs_low + rb.centre[node] / rb.lattice_high * (rb.obs_high - rb.obs_low)
    spread = rb.width[node] / rb.lattice_high * (rb.obs_high - rb.obs_low)
    rng = np.random.default_rng(node)
    return xs + [centre_obs + spread * rng.uniform(-1.0, 1.0, centre_obs.shape) for _ in range(3)]


def _twins_disagree(b: Built, node: int, greedy_before: np.ndarray) -> bool:
    """Whether the split merged a child into an existing rule whose greedy action differs."""
    rb, q = b.rulebase, b.learner.q
    n = greedy_before.shape[0]
    merged = [i for i in range(n) if rb.alive[i] == 1 and i in set(_children(b, node).tolist())]
    return any(greedy_before[i] != greedy_before[node] for i in merged) and q.shape[1] > 1


def _children(b: Built, node: int) -> np.ndarray:
    rb = b.rulebase
    start = int(rb.child_start[node])
    return rb.child_index[start : start + int(rb.child_count[node])]


@SLOW
@given(cases(hierarchical=True, max_splits=20, geometries=(BSPLINE,)))
def test_bspline_splits_keep_q_exactly_and_v_unless_disagreeing_twins_merge(case):
    """BSPLINE: Q(x, j) for every j is unchanged by a split; V(x) and the greedy blend too,
    unless a child merged into a rule with another greedy action (max of an average)."""

    def around(b, node, points, context):
        if context == "before":
            xs = _points_around(b, node, points)
            greedy = np.argmax(b.learner.q[: int(b.rulebase.counts[N_NODES])], axis=1)
            return xs, [reference_values(x, b) for x in xs], greedy
        xs, values, greedy = context
        exact_v = b.rulebase.kind == CRISP or not _twins_disagree(b, node, greedy)
        for x, before in zip(xs, values, strict=True):
            after = reference_values(x, b)
            if exact_v:
                _assert_same_values(before, after, kernel_values(x, b))
            else:
                np.testing.assert_allclose(after[0], before[0], rtol=0, atol=1e-9, err_msg="Q(x, j) changed")

    grow(case, each_split=around)


@SLOW
@given(cases(hierarchical=True, max_splits=20, geometries=(REPLACE,)))
def test_replace_splits_only_reweight_the_estimates_active_before(case):
    """REPLACE: children take the parent's weight and q (or a twin's average with it), so at
    every point the blended Q(x, j) after a split lies between the q[i, j] of the rules that
    were active there before; crisp splits keep every value exactly."""

    def around(b, node, points, context):
        if context == "before":
            xs = _points_around(b, node, points)
            active = [naive_memberships(x, b) > 0 for x in xs]
            return xs, [reference_values(x, b) for x in xs], active, b.learner.q.copy()
        xs, values, active, q_before = context
        for x, before, was_active in zip(xs, values, active, strict=True):
            blended = reference_values(x, b)[0]
            low = q_before[: was_active.shape[0]][was_active].min(axis=0)
            high = q_before[: was_active.shape[0]][was_active].max(axis=0)
            assert (blended >= low - 1e-9).all() and (blended <= high + 1e-9).all()
            if b.rulebase.kind == CRISP:
                _assert_same_values(before, reference_values(x, b), kernel_values(x, b))
        children = _children(b, node)
        assert (b.rulebase.weight[children] == b.rulebase.weight[node]).all(), "unit weights"

    grow(case, each_split=around)


@SLOW
@given(cases(hierarchical=True, max_splits=20))
def test_children_cover_exactly_the_parent_support(case):
    """Both geometries: the children's supports lie inside the parent's and cover it (crisp:
    tile it); no split leaves two rules with the same support (assert_invariants counts)."""

    def around(b, node, points, context):
        if context == "before":
            return None
        rb = b.rulebase
        children = _children(b, node)
        low, high = rb.centre[node] - rb.width[node], rb.centre[node] + rb.width[node]
        c_low, c_high = rb.centre[children] - rb.width[children], rb.centre[children] + rb.width[children]
        assert (c_low >= low).all() and (c_high <= high).all()
        clipped_low = np.maximum(low, 0.0)
        clipped_high = np.minimum(high, rb.lattice_high)
        rng = np.random.default_rng(node)
        for t in clipped_low + (clipped_high - clipped_low) * rng.uniform(0.0, 1.0, (20, low.shape[0])):
            inside = np.all((c_low <= t) & (t <= c_high), axis=1)
            assert inside.any(), "a point of the parent's support outside every child"

    grow(case, each_split=around)


def _line(n_actions=3, grid=4, geometry=BSPLINE):
    """1-D triangular grid on [0, grid - 1]: rule k is centred at x = k."""
    return build("triangular", (grid,), 40, n_actions, geometry=geometry)


def _values_on_a_grid(b: Built):
    xs = np.linspace(0.0, b.layout.grid[0] - 1.0, 61)[:, None]
    return [reference_values(x, b) for x in xs], xs


@pytest.mark.parametrize("agree", [True, False])
def test_neighbouring_splits_merge_twin_children_whatever_their_greedy_actions(agree):
    b = _line()
    q = b.learner.q
    q[:4] = [[3.0, 1.0, 0.0], [2.0, -1.0, 0.5], [0.0, 4.0, 1.0], [1.0, 1.0, 1.0]]
    if agree:
        q[2] = [5.0, 4.0, 1.0]  # greedy action 0, as rule 1's
    assert split(b, 1, SPLIT_ALL, b.max_rules)
    assert int(b.rulebase.counts[N_RULES]) == 6
    before, xs = _values_on_a_grid(b)
    twin = int(b.rulebase.counts[N_NODES]) - 1  # rule 1's right child, centred at 1.5
    assert b.rulebase.centre[twin, 0] == 1.5 * UNIT and b.rulebase.weight[twin] == 0.5
    parent_q = q[2].copy()
    assert split(b, 2, SPLIT_ALL, b.max_rules)
    assert int(b.rulebase.counts[N_RULES]) == 7  # one twin merged: two new rules, not three
    assert duplicate_supports(b) == 0
    assert b.rulebase.weight[twin] == 1.0  # merged: weights add, q is the weight-average
    np.testing.assert_allclose(b.learner.q[twin], 0.5 * (np.array([2.0, -1.0, 0.5]) + parent_q))
    for x, value in zip(xs, before, strict=True):
        after = reference_values(x, b)
        if agree:
            _assert_same_values(value, after, kernel_values(x, b))
        else:  # Q(x, j) is exact; V(x) takes the max of an average, no longer the average of maxes
            np.testing.assert_allclose(after[0], value[0], rtol=0, atol=1e-9)
        assert abs(naive_memberships(x, b).sum() - 1.0) < 1e-12


def test_replace_geometry_children_have_unit_weights_and_merge_without_adding_weight():
    b = _line(geometry=REPLACE)
    b.learner.q[:4] = [[3.0, 1.0, 0.0], [2.0, -1.0, 0.5], [0.0, 4.0, 1.0], [1.0, 1.0, 1.0]]
    assert split(b, 1, SPLIT_ALL, b.max_rules)
    children = _children(b, 1)
    assert (b.rulebase.weight[children] == 1.0).all()
    np.testing.assert_array_equal(b.rulebase.centre[children, 0], [0.5 * UNIT, UNIT, 1.5 * UNIT])
    np.testing.assert_array_equal(b.rulebase.width[children, 0], [0.5 * UNIT] * 3)
    twin = int(children[2])
    assert split(b, 2, SPLIT_ALL, b.max_rules)
    assert int(_children(b, 2)[0]) == twin and b.rulebase.weight[twin] == 1.0
    np.testing.assert_allclose(b.learner.q[twin], [1.0, 1.5, 0.75])  # the plain average of rules 1, 2
    assert duplicate_supports(b) == 0 and int(b.rulebase.counts[N_RULES]) == 7


def test_two_dimensional_neighbouring_splits_merge_and_keep_values():
    b = build("triangular", (3, 3), 80, 2, action_dim=1)
    b.learner.q[:] = np.random.default_rng(1).normal(size=b.learner.q.shape)
    b.learner.q[:, 0] += 10.0  # every rule greedy on action 0: all twins merge
    xs = np.random.default_rng(2).uniform(0.0, 2.0, (50, 2))
    before = [reference_values(x, b) for x in xs]
    for node in (4, 5, 1):  # the centre and two neighbours
        n_rules = int(b.rulebase.counts[N_RULES])
        assert split(b, node, SPLIT_ALL, b.max_rules)
        grown = int(b.rulebase.counts[N_RULES]) - n_rules
        if node != 4:
            assert grown < 8, "neighbouring splits should share (merge) side children"
        for x, value in zip(xs, before, strict=True):
            _assert_same_values(value, reference_values(x, b), kernel_values(x, b))
        before = [reference_values(x, b) for x in xs]


# --- budget and capacity ----------------------------------------------------------------------


@FAST
@given(cases(hierarchical=True, max_splits=30))
def test_budget_is_never_exceeded(case):
    b = grow(case)
    # keep splitting until nothing can be split: the budget still holds after every split (the
    # whole invariants, with the brute-force index check, every 8th split and at the end)
    for count in range(200):
        before = snapshot(b)
        node = int(alive_rules(b)[0])
        if not split(b, node, SPLIT_ALL, b.max_rules):
            assert_unchanged(before, b)
            break
        n_nodes = int(b.rulebase.counts[N_NODES])
        assert int(b.rulebase.counts[N_RULES]) <= b.max_rules
        assert int(b.rulebase.counts[N_RULES]) == int((b.rulebase.alive[:n_nodes] == 1).sum())
        if count % 8 == 7:
            assert_invariants(b)
    assert_invariants(b)


def test_split_refused_when_over_budget_changes_nothing():
    b = _line(grid=3)
    b.learner.q[:] = np.arange(b.learner.q.size).reshape(b.learner.q.shape)
    before = snapshot(b)
    assert not split(b, 1, SPLIT_ALL, 4)  # needs 3 + 2 = 5 rules
    assert_unchanged(before, b)
    assert split(b, 1, SPLIT_ALL, 5)
    assert int(b.rulebase.counts[N_RULES]) == 5


def _shrunk(b: Built, capacity: int, child_capacity: int) -> Built:
    """The same rule base with fewer node and child slots than its layout asks for."""
    arrays = {k: np.array(v) for k, v in b.rulebase._asdict().items()}
    for name in ("centre", "width", "weight", "alive", "child_start", "child_count"):
        arrays[name] = np.ascontiguousarray(arrays[name][:capacity])
    arrays["child_index"] = np.ascontiguousarray(arrays["child_index"][:child_capacity])
    rulebase = make_rulebase(
        b.layout.kind, b.rulebase.obs_low, b.rulebase.obs_high, b.rulebase.lattice_high, arrays
    )
    return Built(b.layout, rulebase, b.learner, b.ws, b.centres, b.max_rules)


@pytest.mark.parametrize("capacity, child_capacity", [(5, 30), (30, 2)])
def test_split_refused_when_capacity_would_be_exceeded_changes_nothing(capacity, child_capacity):
    b = _shrunk(_line(grid=3), capacity, child_capacity)  # 3 roots; a split needs 3 nodes, 3 slots
    before = snapshot(b)
    assert not split(b, 1, SPLIT_ALL, b.max_rules)
    assert_unchanged(before, b)


def test_split_of_an_internal_node_is_refused():
    b = _line(grid=3)
    assert split(b, 1, SPLIT_ALL, b.max_rules)
    before = snapshot(b)
    assert not split(b, 1, SPLIT_ALL, b.max_rules)
    assert_unchanged(before, b)


# --- geometry of the children ----------------------------------------------------------------


@FAST
@given(
    st.integers(1, 3), st.integers(1, 3), st.sampled_from([SPLIT_ALL, SPLIT_WIDEST, SPLIT_ACTION]), st.data()
)
def test_crisp_splits_halve_cells(d, k, mode, data):
    b = build("crisp", (k,) * d, k**d + 60, 2)
    rb = b.rulebase
    for _ in range(data.draw(st.integers(1, 6))):
        node = choose(b, data.draw(st.integers(0, 10**6)))
        parent_centre, parent_width = rb.centre[node].copy(), rb.width[node].copy()
        first = int(rb.counts[N_NODES])
        if not split(b, node, mode, b.max_rules):
            continue
        children = np.arange(first, int(rb.counts[N_NODES]))
        halved = rb.width[children] != parent_width
        n_split = d if mode == SPLIT_ALL else 1
        assert children.shape[0] == 2**n_split
        assert (halved.sum(axis=1) == n_split).all()
        np.testing.assert_array_equal(
            np.where(halved, 2 * rb.width[children], rb.width[children]),
            np.broadcast_to(parent_width, (children.shape[0], d)),
        )
        offsets = np.abs(rb.centre[children] - parent_centre)
        np.testing.assert_array_equal(offsets, np.where(halved, rb.width[children], 0.0))
        assert len({tuple(c) for c in rb.centre[children].tolist()}) == children.shape[0]
        assert (rb.weight[children] == 1.0).all()
        # the children tile the parent cell: one of them holds each point of it
        lattice_points = parent_centre + parent_width * np.random.default_rng(node).uniform(-1, 1, (20, d))
        for t in lattice_points:
            inside = np.all(
                (rb.centre[children] - rb.width[children] <= t)
                & (t < rb.centre[children] + rb.width[children]),
                axis=1,
            )
            assert inside.sum() == 1


@FAST
@given(
    st.sampled_from(["triangular", "crisp"]),
    st.integers(1, 3),
    st.integers(2, 3),
    st.sampled_from([SPLIT_ALL, SPLIT_WIDEST, SPLIT_ACTION]),
    st.lists(fraction, min_size=3, max_size=3),
)
def test_lattice_exactness_after_many_splits(membership, d, k, mode, point):
    b = build(membership, (k,) * d, k**d + 2500, 1)
    rb = b.rulebase
    point = point[:d]
    parents = {}
    for _ in range(5000):  # drill down at one point to the bottom of the lattice (3-D: ~1000 splits)
        node = most_active_rule(b, point)
        first = int(rb.counts[N_NODES])
        if not split(b, node, mode, b.max_rules):
            break
        for child in range(first, int(rb.counts[N_NODES])):
            parents[child] = node
    assert (rb.width[node] == 1.0).all(), "drilling stops at width-1 rules, not earlier"
    n = int(rb.counts[N_NODES])
    centre, width = rb.centre[:n], rb.width[:n]
    assert (centre == np.round(centre)).all() and (width == np.round(width)).all()
    assert (width >= 1.0).all()
    assert (np.log2(width) == np.round(np.log2(width))).all(), "widths are powers of two"
    assert (centre >= 0).all() and (centre <= rb.lattice_high).all()
    for child, parent in parents.items():
        offset = (rb.centre[child] - rb.centre[parent]) / rb.width[child]
        halved = rb.width[child] != rb.width[parent]
        np.testing.assert_array_equal(rb.width[child][halved] * 2, rb.width[parent][halved])
        allowed = {-1.0, 1.0} if rb.kind == CRISP else {-1.0, 0.0, 1.0}
        assert set(offset[halved].tolist()) <= allowed
        assert (offset[~halved] == 0.0).all()
    x = observation(b, point)
    mu = naive_memberships(x, b)
    if rb.kind == CRISP:
        assert sorted(mu[mu > 0].tolist()) == [1.0]
    else:
        assert abs(mu.sum() - 1.0) < 1e-12
    assert_matches_reference(*kernel_match(x, b), mu)


def test_width_one_rules_cannot_be_split():
    b = build("triangular", (2,), 200, 1)
    rb = b.rulebase
    for _ in range(200):
        node = most_active_rule(b, [0.3])
        before = snapshot(b)
        if not split(b, node, SPLIT_ALL, b.max_rules):
            assert_unchanged(before, b)
            break
    assert rb.width[node, 0] == 1.0
    assert rb.width[: int(rb.counts[N_NODES]), 0].min() == 1.0


# --- actions ------------------------------------------------------------------------------------


@st.composite
def box_policies(draw):
    membership = draw(st.sampled_from(["triangular", "crisp"]))
    d = draw(st.integers(1, 3))
    grid = draw(st.integers(2, 4))
    action_dim = draw(st.integers(1, 2))
    low = np.array([draw(st.floats(-5.0, 4.0)) for _ in range(action_dim)])
    high = low + np.array([draw(st.floats(0.01, 5.0)) for _ in range(action_dim)])
    centres = draw(st.integers(2, 4))
    observation_space = spaces.Box(-1.0, 1.0, (d,), dtype=np.float64)
    action_space = spaces.Box(low, high, dtype=np.float64)
    max_rules = draw(st.one_of(st.none(), st.integers(grid**d, grid**d + 20)))
    policy = FuzzyQPolicy(
        observation_space,
        action_space,
        membership=membership,
        grid=grid,
        max_rules=max_rules,
        action_centres=centres,
        seed=draw(st.integers(0, 1000)),
    )
    return policy, action_space


@FAST
@given(box_policies(), st.integers(0, 2**32 - 1), st.floats(0.0, 1.0), st.data())
def test_blended_action_lies_inside_the_action_space(policy_space, seed, epsilon, data):
    policy, action_space = policy_space
    rng = np.random.default_rng(seed)
    q = policy.learner.q
    for mode, pick in data.draw(
        st.lists(
            st.tuples(st.sampled_from([SPLIT_ALL, SPLIT_WIDEST, SPLIT_ACTION]), st.integers(0, 10**6)),
            max_size=5,
        )
    ):
        split_picked_rule(policy, pick, mode, policy.max_rules or 0)
    q[:] = rng.normal(size=q.shape)
    obs = rng.uniform(-1.5, 1.5, (64, policy.layout.n_dims))
    actions = policy.act(obs, epsilon)
    assert actions.shape == (64, action_space.shape[0])
    # inside up to round-off of the centre of sums: sum_i mu_i may be 1 + 1 ulp (test_blended_action_never_exceeds_the_bounds_exactly checks the clip)
    scale = np.maximum(np.abs(action_space.low), np.abs(action_space.high))
    assert (actions >= action_space.low - 1e-13 * scale).all()
    assert (actions <= action_space.high + 1e-13 * scale).all()
    kernel_action = np.zeros(action_space.shape[0])
    act_one(
        obs[0],
        policy.rulebase,
        policy.learner,
        make_workspace(
            1,
            policy.layout.n_dims,
            policy.layout.node_capacity,
            policy.layout.child_capacity,
            q.shape[1],
            False,
        ),
        0,
        epsilon,
        0.0,
        policy.centres_np,
        False,
        kernel_action,
    )
    assert (kernel_action >= action_space.low - 1e-13 * scale).all()
    assert (kernel_action <= action_space.high + 1e-13 * scale).all()


def test_blended_action_never_exceeds_the_bounds_exactly():
    space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float64)
    policy = FuzzyQPolicy(spaces.Box(-1.0, 1.0, (2,), dtype=np.float64), space, grid=5)
    policy.learner.q[:] = [0.0, 0.0, 1.0]  # every rule's greedy action is the top centre, +1
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, (1000, 2))
    actions = policy.act(obs, 0.0)
    assert (actions <= space.high).all(), f"max action {actions.max()!r}"
