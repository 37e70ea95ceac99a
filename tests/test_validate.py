"""validate_rule_base: one crafted array per property, the issue's crafted files, and every entry
point (from_export, HFQL.load, set_parameters, load_state_dict) refusing before anything is copied."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import sb3_hfql  # noqa: F401  (registers the envs)
from sb3_hfql import HFQL
from sb3_hfql.learning import kernels
from sb3_hfql.plotting import state_values
from sb3_hfql.rulebase.geometry import LATTICE_LEVELS
from sb3_hfql.rulebase.validate import (
    RAW_SCORE_COUNT_COLUMNS,
    RULE_STAT_COUNT_COLUMNS,
    RuleBaseError,
    validate_rule_base,
    worst_case_descent,
)
from tests.conftest import Point2DEnv
from tests.crafting import resign, with_zip_state

PAPER_MC = "sb3_hfql/PaperMountainCar-v0"  # the grown fixture (conftest) learns on it


def _state(model):
    return {name: array.copy() for name, array in model.policy.numpy_state().items()}


def _check(model, arrays):
    validate_rule_base(arrays, model.policy.numpy_state(), model.policy.layout)


def _internal(arrays, roots: bool | None = None):
    n_nodes = int(arrays["counts"][0])
    internal = np.flatnonzero(arrays["alive"][:n_nodes] == 0)
    n_roots = int(np.prod(arrays["root_shape"]))
    if roots is True:
        internal = internal[internal < n_roots]
    elif roots is False:
        internal = internal[internal >= n_roots]
    return [int(i) for i in internal]


def _leaves(arrays):
    n_nodes = int(arrays["counts"][0])
    return [int(i) for i in np.flatnonzero(arrays["alive"][:n_nodes] == 1)]


def _children(arrays, node):
    start, count = int(arrays["child_start"][node]), int(arrays["child_count"][node])
    return [int(c) for c in arrays["child_index"][start : start + count]]


# -- crafted rule bases ----------------------------------------------------------------------------
def every_node_points_at_every_slot(arrays):
    """The issue's file (a): each internal node's child range is the whole used range, which lists
    the rules first and the internal nodes last (the order that grows a descent's stack most)."""
    slots = int(arrays["counts"][2])
    used = arrays["child_index"][:slots]
    arrays["child_index"][:slots] = used[np.argsort(-arrays["alive"][used], kind="stable")]
    for node in _internal(arrays):
        arrays["child_start"][node], arrays["child_count"][node] = 0, slots


def root_lists_the_other_roots(arrays):
    """The issue's file (b): an internal root lists the other roots again, after its own children
    (its range moved last and extended, so every other property holds)."""
    n_roots = int(np.prod(arrays["root_shape"]))
    root = _internal(arrays, roots=True)[0]
    ranges = {node: _children(arrays, node) for node in _internal(arrays)}
    slots: list[int] = []
    for node in sorted(ranges, key=lambda n: (n == root, int(arrays["child_start"][n]))):
        arrays["child_start"][node] = len(slots)
        slots += ranges[node]
    others = [r for r in range(n_roots) if r != root]
    arrays["child_count"][root] += len(others)
    slots += others
    arrays["child_index"][: len(slots)] = slots
    arrays["counts"][2] = len(slots)


def small_model():
    """4 roots (grid 2 on a 2-D box), room for 104 nodes and 312 child slots."""
    return HFQL(Point2DEnv(), variant="HFQL", grid=2, max_rules=25, seed=0)


def with_tree(model, tree: dict[int, list[int]], alive: set[int]):
    """Arrays of ``model`` (fresh) rewired to ``tree`` (node -> children), ``alive`` the rules."""
    arrays = _state(model)
    nodes = sorted({*range(4), *tree, *(c for cs in tree.values() for c in cs)})
    slot = 0
    for node, children in tree.items():
        arrays["child_start"][node], arrays["child_count"][node] = slot, len(children)
        arrays["child_index"][slot : slot + len(children)] = children
        slot += len(children)
    arrays["alive"][:] = 0
    arrays["alive"][sorted(alive)] = 1
    n_nodes = max(nodes) + 1
    arrays["centre"][4:n_nodes] = 2.0**19
    arrays["width"][4:n_nodes] = 2.0**18
    arrays["weight"][4:n_nodes] = 1.0
    arrays["counts"][:] = [n_nodes, len(alive), slot]
    return arrays


def n_rules_103_with_max_rules_25(model):
    """The issue's third file: 103 rules in a rule base whose budget is 25 (root 0 holds 100
    lattice-aligned children; every other property holds)."""
    arrays = _state(model)
    centres = [(k * 2.0**14, m * 2.0**14) for k in range(10) for m in range(10)]
    arrays["alive"][0] = 0
    arrays["child_start"][0], arrays["child_count"][0] = 0, 100
    for n, centre in enumerate(centres):
        node = 4 + n
        arrays["centre"][node] = centre
        arrays["width"][node] = 2.0**14
        arrays["weight"][node] = 0.25
        arrays["alive"][node] = 1
        arrays["child_index"][n] = node
    arrays["counts"][:] = [104, 103, 100]
    return arrays


# -- every rule base training makes is accepted ------------------------------------------------------
@pytest.mark.parametrize(
    "make",
    [
        lambda: HFQL("MountainCar-v0", variant="HQL", max_rules=20, min_samples=5, seed=0).learn(3000),
        lambda: HFQL(Point2DEnv(), variant="HFQL", max_rules=40, min_samples=3, seed=1).learn(3000),
        lambda: HFQL("MountainCar-v0", membership="crisp", grid=5, seed=0).learn(500),
        lambda: HFQL(
            gym.make("sb3_hfql/RobotNavEmpty-v0"), variant="HFQL", max_rules=60, min_samples=3, seed=0
        ).learn(3000),
    ],
    ids=["HQL", "HFQL-box", "QL", "HFQL-5-inputs-widest"],
)
def test_trained_rule_bases_are_valid(make):
    model = make()
    arrays = _state(model)
    _check(model, arrays)
    largest, matched = worst_case_descent(arrays, model.policy.layout.n_roots)
    assert largest <= model.policy.layout.child_capacity + 1
    assert matched <= model.policy.n_rules


def test_grown_rule_base_is_valid(grown):
    state = _state(grown)
    n_nodes, slots = int(state["counts"][0]), int(state["counts"][2])
    indegree = np.bincount(state["child_index"][:slots], minlength=n_nodes)
    assert (indegree > 1).any(), "the fixture must hold a merged twin (a node with two parents)"
    _check(grown, state)


@pytest.mark.parametrize(
    "make",
    [
        lambda: HFQL("MountainCar-v0", variant="HQL", max_rules=20, min_samples=3, seed=0).learn(3000),
        lambda: HFQL(Point2DEnv(), variant="HFQL", max_rules=40, min_samples=3, seed=1).learn(3000),
    ],
    ids=["crisp-discrete", "triangular-box"],
)
def test_a_hole_in_the_rule_base_gets_the_empty_match_sets_action(make):
    """Coverage is not validated (see rulebase.validate): a crafted file whose grown rules shrink to
    width 1 leaves holes. Found by the fuzz test (a ZeroDivisionError in predict, before the kernels
    defined the empty match set): predict and learn must go on, with the documented action."""
    model = make()
    arrays = _state(model)
    n_nodes, n_roots = int(arrays["counts"][0]), model.policy.layout.n_roots
    grown_rules = [i for i in _leaves(arrays) if i >= n_roots]
    assert grown_rules, "the model must have split"
    arrays["width"][grown_rules[::2]] = 1.0  # every other one: holes beside covered points
    arrays["q"][:n_nodes] = 5.0  # a hole reads 0, every covered point 5
    _check(model, arrays)  # accepted: the geometry is valid, only coverage is lost
    model.policy.load_state_dict({name: th.from_numpy(a) for name, a in arrays.items()})
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    obs = np.random.default_rng(0).uniform(low, high, size=(500, low.shape[0])).astype(np.float32)
    for deterministic in (True, False):
        actions, _ = model.predict(obs, deterministic=deterministic)
        assert model.action_space.contains(actions[0]) and np.isfinite(actions).all()
    in_hole = state_values(model, obs) == 0.0
    assert in_hole.any() and not in_hole.all()
    actions, _ = model.predict(obs[in_hole], deterministic=True)
    centres = model.policy.centres_np
    expected = (
        np.zeros(1) if hasattr(model.action_space, "n") else np.clip(0.0, centres.min(0), centres.max(0))
    )
    got = np.asarray(actions, dtype=np.float64).reshape(len(actions), -1)
    np.testing.assert_array_equal(got, np.tile(expected, (len(actions), 1)))
    model.learn(500)  # steps into and out of the holes


def test_count_columns_are_the_kernels():
    assert RULE_STAT_COUNT_COLUMNS == (kernels.VISITS, kernels.ACTIVATION)
    assert RAW_SCORE_COUNT_COLUMNS == (kernels.RAW_N, kernels.RAW_SUM_SQ)


# -- one property per crafted array -------------------------------------------------------------------
def _set(name, index, value):
    def change(arrays):
        arrays[name][index] = value

    return change


def _on_internal(name, value, roots=None):
    return lambda a: a[name].__setitem__(_internal(a, roots)[0], value(a) if callable(value) else value)


def _duplicate_child(arrays):
    node = next(n for n in _internal(arrays) if arrays["child_count"][n] >= 2)
    start = arrays["child_start"][node]
    arrays["child_index"][start + 1] = arrays["child_index"][start]


def _shrink_a_range(arrays):
    node = next(n for n in _internal(arrays) if arrays["child_count"][n] >= 2)
    arrays["child_count"][node] -= 1


def _child_of(arrays):
    """(parent, child) of an edge whose child is a rule with no other parent."""
    slots = int(arrays["counts"][2])
    indegree = np.bincount(arrays["child_index"][:slots], minlength=int(arrays["counts"][0]))
    for parent in _internal(arrays):
        for child in _children(arrays, parent):
            if arrays["alive"][child] == 1 and indegree[child] == 1:
                return parent, child
    raise AssertionError("no such edge")


def _stick_out(arrays):
    parent, child = _child_of(arrays)
    top = arrays["lattice_high"]
    for k in range(top.shape[0]):  # move the child to its parent's edge, staying on the lattice
        for sign in (1, -1):
            c = arrays["centre"][parent, k] + sign * arrays["width"][parent, k]
            if 0 <= c <= top[k]:
                arrays["centre"][child, k] = c
                return
    raise AssertionError("no room to move the child")


def _as_wide_as_parent(arrays):
    parent, child = _child_of(arrays)
    arrays["centre"][child] = arrays["centre"][parent]
    arrays["width"][child] = arrays["width"][parent]


CRAFTED = [
    ("names", lambda a: a.pop("q"), r"lacks the policy buffer\(s\) \['q'\]"),
    (
        "extra-name",
        lambda a: a.update(evil=np.zeros(1)),
        r"holds \['evil'\], which this policy does not have",
    ),
    ("dtype", lambda a: a.update(q=a["q"].astype(np.float32)), r"'q' breaks 'dtype float64'"),
    ("shape", lambda a: a.update(weight=a["weight"][:-1]), r"'weight' breaks 'shape \(129,\)"),
    ("static-bounds", _set("obs_high", 0, 0.6), r"'obs_high' breaks 'equal to the policy's own"),
    ("static-candidates", _set("candidate_actions", (0, 0), -0.5), r"'candidate_actions' breaks 'equal"),
    ("static-root-grid", _set("root_strides", 0, 1), r"'root_strides' breaks 'equal"),
    ("nan-q", _set("q", (3, 1), np.nan), r"'q' breaks 'all floats finite': nan at index \[3, 1\]"),
    ("inf-unused-row", _set("convergence", (-1, 0), np.inf), r"'convergence' breaks 'all floats finite'"),
    ("nodes-below-roots", _set("counts", 0, 8), r"'counts' breaks 'n_roots <= n_nodes <= capacity'"),
    ("nodes-above-capacity", _set("counts", 0, 130), r"'counts' breaks 'n_roots <= n_nodes <= capacity'"),
    ("slots-above-capacity", _set("counts", 2, 388), r"'counts' breaks '0 <= child slots <= child capacity'"),
    ("negative-slots", _set("counts", 2, -1), r"'counts' breaks '0 <= child slots"),
    ("alive-two", _set("alive", 5, 2), r"'alive' breaks 'only 0 and 1': node 5 holds 2"),
    ("unused-alive", _set("alive", -1, 1), r"'alive' breaks 'unused nodes blank'"),
    ("unused-children", _set("child_count", -1, 3), r"'child_count' breaks 'unused nodes blank'"),
    ("rule-count", lambda a: a["counts"].__setitem__(1, 29), r"'counts' breaks 'n_rules == alive nodes'"),
    (
        "leaf-with-children",
        lambda a: a["child_count"].__setitem__(_leaves(a)[0], 1),
        r"'child_count' breaks 'alive nodes have no children'",
    ),
    (
        "internal-without-children",
        _on_internal("child_count", 0),
        r"'child_count' breaks 'internal nodes have children'",
    ),
    ("range-past-slots", _on_internal("child_start", lambda a: a["counts"][2]), r"inside the used slots"),
    ("range-negative", _on_internal("child_start", -1), r"'child_start' breaks 'child ranges inside"),
    ("range-int64-overflow", _on_internal("child_start", 2**63 - 1), r"child ranges inside the used slots"),
    ("issue-a-whole-range", every_node_points_at_every_slot, r"child ranges pairwise disjoint"),
    ("slot-without-owner", _shrink_a_range, r"'child_count' breaks 'every used slot belongs"),
    ("child-out-of-range", _set("child_index", 0, 10_000), r"'child_index' breaks 'children are used nodes'"),
    ("child-negative", _set("child_index", 0, -1), r"'child_index' breaks 'children are used nodes'"),
    (
        "issue-b-roots-again",
        root_lists_the_other_roots,
        r"'child_index' breaks 'roots are never anyone's child'",
    ),
    ("duplicate-child", _duplicate_child, r"'child_index' breaks 'children of one node distinct'"),
    ("root-moved", _set("centre", (0, 0), 2.0**20), r"'centre' breaks 'roots are the initial grid'"),
    ("root-narrowed", _set("width", (1, 1), 2.0**19), r"'width' breaks 'roots are the initial grid'"),
    ("centre-fraction", _set("centre", (12, 0), 0.5), r"'centre' breaks 'integers on the lattice"),
    ("centre-off-lattice", _set("centre", (12, 1), -2.0), r"'centre' breaks 'integers on the lattice"),
    ("width-not-power", _set("width", (12, 0), 3.0), r"'width' breaks 'powers of two in \[1, root width\]'"),
    ("width-below-one", _set("width", (12, 0), 0.5), r"'width' breaks 'powers of two"),
    ("width-above-root", _set("width", (12, 0), 2.0**21), r"'width' breaks 'powers of two"),
    ("width-zero", _set("width", (12, 0), 0.0), r"'width' breaks 'powers of two"),
    ("support-outside-parent", _stick_out, r"'centre' breaks 'a child's support inside its parent's'"),
    ("not-narrower", _as_wide_as_parent, r"'centre' breaks 'a child narrower than its parent'"),
    (
        "weight-zero",
        _set("weight", 12, 0.0),
        r"'weight' breaks 'within \[1e-200, 1e\+200\] for every node .*': node 12",
    ),
    ("weight-negative-internal", _on_internal("weight", -1.0), r"'weight' breaks 'within .* \(positive"),
    ("weight-subnormal", _set("weight", 12, 1e-310), r"'weight' breaks 'within .*not subnormal\)': node 12"),
    ("weight-huge", _set("weight", 12, 1e300), r"'weight' breaks 'within .*': node 12 has weight 1e\+300"),
    ("negative-visits", _set("rule_stats", (3, 0), -1.0), r"'rule_stats' breaks 'counts non-negative'"),
    ("negative-activation", _set("rule_stats", (3, 1), -0.5), r"'rule_stats' breaks 'counts non-negative'"),
    ("negative-samples", _set("raw_scores", (3, 1, 0), -1.0), r"'raw_scores' breaks 'counts non-negative'"),
    (
        "negative-sum-sq",
        _set("raw_scores", (3, 1, 2), -1.0),
        r"'raw_scores' breaks 'counts non-negative': -1\.0 at index \[3, 1, 2\]",
    ),
]


@pytest.mark.parametrize("name,change,message", CRAFTED, ids=[c[0] for c in CRAFTED])
def test_each_property_is_checked(grown, name, change, message):
    arrays = _state(grown)
    _check(grown, arrays)  # the unchanged arrays pass
    change(arrays)
    with pytest.raises(RuleBaseError, match=message):
        _check(grown, arrays)


def test_n_rules_above_max_rules():
    model = small_model()
    arrays = n_rules_103_with_max_rules_25(model)
    with pytest.raises(
        RuleBaseError, match=r"'counts' breaks 'n_rules <= max_rules': 103 rules with max_rules=25"
    ):
        _check(model, arrays)
    arrays["alive"][5:104] = 0  # the same tree with 4 of its 100 children alive breaks other properties
    arrays["counts"][1] = 4
    with pytest.raises(RuleBaseError, match=r"'child_count' breaks 'internal nodes have children'"):
        _check(model, arrays)


def test_orphan_is_unreachable():
    model = small_model()
    arrays = with_tree(model, {0: [5]}, alive={1, 2, 3, 4, 5})
    with pytest.raises(
        RuleBaseError, match=r"'child_index' breaks 'every used node reachable from the roots': node 4"
    ):
        _check(model, arrays)


def test_cycle_is_found_by_the_topological_sort():
    model = small_model()
    arrays = with_tree(model, {0: [4, 5], 4: [5], 5: [4]}, alive={1, 2, 3})
    with pytest.raises(RuleBaseError, match=r"'child_index' breaks 'the child graph is acyclic'"):
        _check(model, arrays)


def test_a_twin_below_a_later_parent_is_not_a_cycle():
    """A merged twin may have a lower index than one of its parents (and two parents)."""
    model = small_model()
    # node 4 hangs below root 0 and below node 5; rule 6 below both 4 and 5
    tree = {0: [4, 5], 5: [4, 6], 4: [6]}
    arrays = with_tree(model, tree, alive={1, 2, 3, 6})
    top = float(arrays["lattice_high"][0])
    arrays["centre"][4], arrays["width"][4] = (0.0, 0.0), (2.0**19, 2.0**19)
    arrays["centre"][5], arrays["width"][5] = (0.0, 0.0), (2.0**20, 2.0**19)
    arrays["centre"][6], arrays["width"][6] = (0.0, 0.0), (2.0**18, 2.0**18)
    assert top == 2.0**20
    _check(model, arrays)
    assert worst_case_descent(arrays, 4) == (3, 4)  # 5 pushes in all, at most 3 at once


def test_depth_bound():
    model = small_model()
    max_depth = LATTICE_LEVELS * 2
    chain = {0: [4], **{node: [node + 1] for node in range(4, 4 + max_depth)}}
    arrays = with_tree(model, chain, alive={1, 2, 3, 4 + max_depth})
    with pytest.raises(RuleBaseError, match=rf"'child_index' breaks 'depth at most {max_depth}"):
        _check(model, arrays)
    chain.pop(4 + max_depth - 1)  # one level less: the graph is fine (the geometry check comes next)
    arrays = with_tree(model, chain, alive={1, 2, 3, 4 + max_depth - 1})
    with pytest.raises(RuleBaseError, match=r"'centre' breaks 'a child narrower than its parent'"):
        _check(model, arrays)


def test_the_issues_crafted_files_overflow_the_reference_descent():
    """What the validation refuses is what would overflow match_set's buffers: a crisp rule base
    grown to its budget one input at a time (21 splits: 21 internal nodes, 42 slots), crafted as in
    the issue."""
    model = HFQL(
        "MountainCar-v0",
        variant="HQL",
        max_rules=25,
        min_samples=3,
        expansion_policy="td_error",
        split_dims="widest",
        seed=0,
    ).learn(6000)
    assert model.n_rules == 25
    layout = model.policy.layout
    arrays = _state(model)
    every_node_points_at_every_slot(arrays)
    largest, _ = worst_case_descent(arrays, layout.n_roots)
    assert largest > layout.child_capacity + 1  # the search stack (313 entries) would overflow
    with pytest.raises(RuleBaseError, match="pairwise disjoint"):
        _check(model, arrays)


def test_a_root_listed_as_a_child_is_counted_twice_by_the_reference_descent(grown):
    arrays = _state(grown)
    root_lists_the_other_roots(arrays)
    _, matched = worst_case_descent(arrays, grown.policy.layout.n_roots)
    assert matched > grown.n_rules  # alive roots counted twice: the match set could overflow
    with pytest.raises(RuleBaseError, match="roots are never anyone's child"):
        _check(grown, arrays)


# -- a property: whatever validate accepts keeps the reference descent within the buffers -----------------
MUTABLE = ("alive", "child_start", "child_count", "child_index", "counts")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_accepted_rule_bases_fit_the_buffers(grown, data):
    arrays = _state(grown)
    for _ in range(data.draw(st.integers(1, 3))):
        name = data.draw(st.sampled_from(MUTABLE))
        index = data.draw(st.integers(0, arrays[name].shape[0] - 1))
        arrays[name][index] = data.draw(st.integers(-2, 140))
    try:
        _check(grown, arrays)
    except RuleBaseError:
        return
    layout = grown.policy.layout
    largest, matched = worst_case_descent(arrays, layout.n_roots)
    assert largest <= layout.child_capacity + 1 and matched <= int(arrays["counts"][1])


# -- every entry point refuses before anything is copied --------------------------------------------------
def test_load_state_dict_refuses_before_copying(grown):
    policy = grown.policy
    before = _state(grown)
    state = {name: th.from_numpy(array.copy()) for name, array in before.items()}
    every_node_points_at_every_slot({name: t.numpy() for name, t in state.items()})
    state["q"].fill_(7.0)  # a valid change that must not land either
    with pytest.raises(ValueError, match="pairwise disjoint"):
        policy.load_state_dict(state)
    for name, array in before.items():
        np.testing.assert_array_equal(policy.numpy_state()[name], array, err_msg=name)
    with pytest.raises(ValueError, match=r"buffer 'q' must be a tensor, got list"):
        policy.load_state_dict({**state, "q": [1.0]})
    with pytest.raises(ValueError, match=r"buffer 'q' \(torch.bfloat16"):
        policy.load_state_dict({**state, "q": state["q"].to(th.bfloat16)})


def test_set_parameters_partial_update_is_validated(grown):
    model = grown
    q = model.policy.q.clone()
    with pytest.raises(ValueError, match=r"'weight' breaks 'within .* \(positive, not subnormal\)'"):
        model.set_parameters({"policy": {"weight": th.zeros_like(model.policy.weight)}}, exact_match=False)
    assert th.equal(model.policy.q, q)
    model.set_parameters({"policy": {"q": q + 1.0}}, exact_match=False)  # a valid partial update lands
    assert th.equal(model.policy.q, q + 1.0)
    model.set_parameters({"policy": {"q": q}}, exact_match=False)


@pytest.mark.parametrize(
    "craft,message",
    [
        (every_node_points_at_every_slot, "child ranges pairwise disjoint"),
        (root_lists_the_other_roots, "roots are never anyone's child"),
    ],
    ids=["issue-a", "issue-b"],
)
def _crafted_files(model, arrays, tmp_path):
    """An export and an SB3 zip of ``model`` that carry ``arrays``, re-signed."""
    json_path, npz_path = model.export(tmp_path / "crafted")
    resign(json_path, npz_path, arrays)
    model.save(tmp_path / "good.zip")
    state = {name: th.from_numpy(array) for name, array in arrays.items()}
    return json_path, with_zip_state(tmp_path / "good.zip", tmp_path / "crafted.zip", state)


@pytest.mark.parametrize(
    "craft,message",
    [
        (every_node_points_at_every_slot, "child ranges pairwise disjoint"),
        (root_lists_the_other_roots, "roots are never anyone's child"),
    ],
    ids=["issue-a", "issue-b"],
)
def test_crafted_files_are_refused_by_every_loader(grown, tmp_path, craft, message):
    arrays = _state(grown)
    craft(arrays)
    json_path, zip_path = _crafted_files(grown, arrays, tmp_path)
    with pytest.raises(ValueError, match=rf"crafted\.npz: array 'child_\w+' breaks '{message}"):
        HFQL.from_export(json_path)
    with pytest.raises(ValueError, match=rf"crafted\.zip.*is a corrupted HFQL model: .*breaks '{message}"):
        HFQL.load(zip_path)
    with pytest.raises(ValueError, match=message):
        grown.set_parameters(str(zip_path))


def test_n_rules_103_is_refused_by_every_loader(tmp_path):
    model = small_model()
    json_path, zip_path = _crafted_files(model, n_rules_103_with_max_rules_25(model), tmp_path)
    with pytest.raises(ValueError, match=r"'n_rules <= max_rules': 103 rules with max_rules=25"):
        HFQL.from_export(json_path)
    with pytest.raises(ValueError, match=r"corrupted HFQL model: .*103 rules with max_rules=25"):
        HFQL.load(zip_path)


def test_from_rules_validates(monkeypatch):
    calls = []
    original = sb3_hfql.policies.FuzzyQPolicy.check_rule_base
    monkeypatch.setattr(
        sb3_hfql.policies.FuzzyQPolicy, "check_rule_base", lambda self: calls.append(original(self))
    )
    HFQL.from_rules(PAPER_MC, {"grid": [3, 3], "default": 1})
    assert len(calls) == 1
