"""Fuzzy tile coding (``tilings``): shifted copies of a uniform grid learning as one rule base."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from sb3_hfql import HFQL
from sb3_hfql.config import MAX_TILINGS
from sb3_hfql.learning.kernels import find_match_set, make_workspace
from sb3_hfql.rulebase.geometry import (
    UNIT,
    RuleBaseLayout,
    initial_arrays,
    tiling_displacements,
    tiling_offsets,
)
from sb3_hfql.rulebase.index import make_rulebase
from sb3_hfql.rulebase.match import memberships_reference


def _rulebase(layout: RuleBaseLayout):
    d = layout.n_dims
    return make_rulebase(
        layout.kind,
        np.zeros(d),
        np.ones(d),
        layout.lattice_high(),
        initial_arrays(layout),
        tiling_offsets(layout),
    )


@pytest.mark.parametrize("membership", ["triangular", "crisp"])
@pytest.mark.parametrize("grid, tilings", [((3, 4), 4), ((2, 3, 2), 3), ((5,), 8), ((4, 4), 1)])
def test_the_match_set_is_every_copy_s_active_rules_normalised_over_all(membership, grid, tilings):
    layout = RuleBaseLayout(membership, grid, None, tilings)
    rulebase = _rulebase(layout)
    ws = make_workspace(1, layout.n_dims, layout.node_capacity, layout.child_capacity, 2, traces=False)
    rules = np.zeros(layout.node_capacity, dtype=np.int64)
    mu = np.zeros(layout.node_capacity)
    rng = np.random.default_rng(0)
    # points inside, outside (clipped onto the edges), and on set boundaries of every copy
    points = rng.uniform(-0.2, 1.2, (600, layout.n_dims))
    points[::3] = np.round(points[::3] * 8) / 8
    for x in points:
        reference = memberships_reference(x, rulebase)
        assert reference.sum() > 0  # copy 0 covers every point
        count = find_match_set(x, rulebase, ws, rules, mu)
        found = np.zeros_like(reference)
        found[rules[:count]] = mu[:count]
        np.testing.assert_allclose(found, reference / reference.sum(), atol=1e-12)
        assert len(set(rules[:count].tolist())) == count  # each rule once


def test_copies_are_shifted_on_every_input_by_distinct_lattice_fractions():
    layout = RuleBaseLayout("triangular", (3, 3, 3, 3), None, 8)
    offsets = tiling_offsets(layout)
    assert offsets.shape == (8, 4)
    assert not offsets[0].any()  # copy 0 is the grid itself
    assert np.all(offsets == np.floor(offsets)) and np.all((offsets >= 0) & (offsets < UNIT))
    for k in range(4):  # a power of two shifts every input to 8 distinct places
        assert len(set(offsets[:, k].tolist())) == 8
    centre = initial_arrays(layout)["centre"]
    np.testing.assert_array_equal(centre[81:162] - centre[:81], np.broadcast_to(offsets[1], (81, 4)))


@pytest.mark.parametrize("tiles", range(2, MAX_TILINGS + 1))
def test_every_tiling_count_shifts_every_input_to_distinct_places(tiles):
    layout = RuleBaseLayout("crisp", (2,) * 6, None, tiles)
    offsets = tiling_offsets(layout)
    for k in range(6):  # 2i + 1 alone would leave input 1 unshifted at 3, 6, 9, ... copies
        assert len(set(offsets[:, k].tolist())) == tiles, (tiles, k, offsets[:, k])
    displacement = tiling_displacements(6, tiles)
    assert all(math.gcd(int(d), tiles) == 1 and d % 2 == 1 for d in displacement)
    assert np.all(np.diff(displacement) > 0)
    if tiles & (tiles - 1) == 0:  # a power of two: the classic 1, 3, 5, ... (the measured 4 and 8)
        np.testing.assert_array_equal(displacement, 2 * np.arange(6) + 1)


def test_defaults_with_tilings_are_a_uniform_tiled_grid_that_learns_saves_and_copies(tmp_path):
    model = HFQL("CartPole-v1", tilings=4, seed=0)
    layout = model.policy.layout
    # max_rules="auto" with tilings: the uniform grid; the default grid counts every copy's rules
    assert (layout.membership, layout.grid, layout.max_rules, layout.tilings) == (
        "triangular",
        (5, 5, 5, 5),
        None,
        4,
    )
    assert model.n_rules == 4 * 5**4
    model.learn(3_000)
    assert model.policy.rule_stats.numpy()[625:, 0].sum() > 0  # the shifted copies learn too
    assert "4 shifted copies of a uniform grid" in str(model.rules(top=1))
    model.save(tmp_path / "tiled.zip")
    loaded = HFQL.load(tmp_path / "tiled.zip")
    clone = copy.deepcopy(model)
    states = np.random.default_rng(1).uniform(-1, 1, (200, 4)).astype(np.float32)
    expected = model.predict(states, deterministic=True)[0]
    assert loaded.tilings == 4 and loaded.policy.layout == layout
    np.testing.assert_array_equal(loaded.predict(states, deterministic=True)[0], expected)
    np.testing.assert_array_equal(clone.predict(states, deterministic=True)[0], expected)
    clone.learn(500)  # a copy learns into its own arrays
    np.testing.assert_array_equal(model.predict(states, deterministic=True)[0], expected)


def test_a_model_saved_before_tilings_existed_loads_as_one_grid(tmp_path):
    model = HFQL("MountainCarContinuous-v0", seed=0)
    del model.__dict__["tilings"]  # as a v0.2 save holds it
    model.save(tmp_path / "old.zip")
    loaded = HFQL.load(tmp_path / "old.zip")
    assert loaded.tilings == 1 and loaded.policy.layout.tilings == 1


@pytest.mark.parametrize(
    "env_id, kwargs, message",
    [
        ("MountainCarContinuous-v0", dict(tilings=0), r"tilings must be a whole number in \[1, 32\]"),
        ("MountainCarContinuous-v0", dict(tilings=33), r"tilings must be a whole number in \[1, 32\]"),
        ("MountainCarContinuous-v0", dict(tilings=2.0), r"tilings must be a whole number.*float"),
        ("MountainCarContinuous-v0", dict(tilings=True), r"tilings must be a whole number.*bool"),
        ("MountainCarContinuous-v0", dict(tilings="4"), r"tilings must be a whole number.*str"),
        ("MountainCarContinuous-v0", dict(tilings=2, max_rules=100), r"max_rules=100 .*pass max_rules=None"),
        ("MountainCarContinuous-v0", dict(tilings=2, variant="HFQL"), r"variants HQL/HFQL grow"),
        ("FrozenLake-v1", dict(tilings=2), r"tabular.*drop tilings"),
        (
            "MountainCarContinuous-v0",
            dict(policy_kwargs=dict(tilings=2)),
            r"tilings",
        ),
    ],
)
def test_bad_tilings_name_the_problem_and_the_fix(env_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        HFQL(env_id, **kwargs)


def test_rules_cannot_be_written_into_tiled_copies():
    spec = {
        "inputs": [{"name": "x", "labels": ["L", "H"]}, {"name": "v", "labels": ["N", "P"]}],
        "rules": ["IF x is L THEN action 1"],
    }
    with pytest.raises(ValueError, match="tilings=2 shifted copies.*tilings=1"):
        HFQL.from_rules("MountainCarContinuous-v0", spec, tilings=2)


def test_the_memory_cap_names_the_tilings(monkeypatch):
    monkeypatch.setenv("SB3_HFQL_MEMORY_LIMIT", str(10**6))
    with pytest.raises(ValueError, match="over 32 tilings.*lower grid, tilings or max_rules"):
        HFQL("MountainCarContinuous-v0", tilings=32, grid=30)


def test_a_tiled_export_is_not_read_back_as_one_grid(tmp_path):
    from sb3_hfql.deploy import DeployError, export_fll

    path = export_fll(HFQL("MountainCarContinuous-v0", tilings=2, grid=3), tmp_path / "tiled.fll")
    with pytest.raises(DeployError, match="uniform partitions only.*grown or tiled"):
        HFQL.from_fll(path, "MountainCarContinuous-v0")
