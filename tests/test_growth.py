"""Issue 10's growth options: their validation, their effect on HFQL.learn and the engine, and
the pieces behind them (the median of the margin, forgetting raw scores, the match-set index,
the greedy test's two completion readings, the engine's growth log)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from stable_baselines3.common.callbacks import BaseCallback

from envs.mountain_car import mountain_car_step
from sb3_hfql import HFQL
from sb3_hfql.batched import greedy_test, random_starts, run_batch
from sb3_hfql.batched import test_grid as grid_points
from sb3_hfql.learning.expansion import (
    BSPLINE,
    REPLACE,
    SPLIT_WIDEST,
    VARIANCE,
    growth_due,
    make_growth,
    median_of,
    raw_score_sd,
)
from sb3_hfql.policies import TRAINED_BUFFERS
from sb3_hfql.rulebase.geometry import N_NODES
from sb3_hfql.rulebase.index import rebuild_index
from sb3_hfql.rulebase.match import memberships_reference

PAPER_CAR = "sb3_hfql/PaperMountainCar-v0"
GROWN = dict(variant="HFQL", max_rules=40, min_samples=3, seed=0)


def paper_car(max_episode_steps: int = 60) -> gym.Env:
    return gym.make(PAPER_CAR, max_episode_steps=max_episode_steps)


# --- validation: each bad value names the argument, the value and the fix ------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(split_maturity="yes"), r"split_maturity must be True or False, got 'yes'"),
        (dict(split_maturity=1), r"split_maturity must be True or False, got 1"),
        (
            dict(split_margin=-1.0),
            r"split_margin must be in \[0, inf\] \(a multiple of the median score; 0 turns the margin off\), got -1.0",
        ),
        (
            dict(split_margin=float("nan")),
            r"split_margin must be a finite number.*0 turns the margin off.*nan",
        ),
        (
            dict(split_margin=float("inf")),
            r"split_margin must be a finite number.*0 turns the margin off.*inf",
        ),
        (dict(split_margin="2"), r"split_margin must be a number.*0 turns the margin off.*'2'"),
        (
            dict(split_interval=0),
            r"split_interval must be a whole number >= 1 \(episodes between splits; 1 splits every episode\), got 0",
        ),
        (dict(split_interval=2.5), r"split_interval must be a whole number >= 1 .*got 2.5"),
        (dict(split_interval=True), r"split_interval must be a whole number.*got True"),
        (dict(split_timing="always"), r"split_timing must be one of \['episode', 'step'\], got 'always'"),
        (
            dict(split_geometry="spline"),
            r"split_geometry must be one of \['bspline', 'replace'\], got 'spline'",
        ),
        (
            dict(raw_score_window=1),
            r"raw_score_window must be a whole number >= 2 \(samples; None keeps every sample, as the paper\), got 1",
        ),
        (
            dict(raw_score_window=50.0),
            r"raw_score_window must be a whole number.*None keeps every sample.*got 50.0",
        ),
        (
            dict(raw_score_window=10, min_samples=20),
            r"raw_score_window=10 .* never reaches min_samples=20; raise raw_score_window above min_samples",
        ),
    ],
)
def test_bad_growth_settings_are_refused_with_the_fix(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HFQL(paper_car(), **dict(GROWN, **kwargs))


def test_growth_settings_reach_the_kernels_and_survive_save_and_load(tmp_path):
    kwargs = dict(
        split_maturity=True,
        split_margin=1.5,
        split_interval=3,
        split_timing="step",
        split_geometry="replace",
        raw_score_window=200,
        split_dims="widest",
    )
    model = HFQL(paper_car(), **dict(GROWN, **kwargs))
    growth = model.expansion_settings
    assert (growth.mature, growth.margin, growth.interval, growth.each_step) == (True, 1.5, 3, True)
    assert growth.geometry == REPLACE and growth.split_mode == SPLIT_WIDEST and growth.max_rules == 40
    assert growth.converged_level == model.kernel_settings.converged_level
    assert model.kernel_settings.raw_score_decay == 1.0 - 1.0 / 200
    model.learn(3000)
    model.save(tmp_path / "grown")
    loaded = HFQL.load(tmp_path / "grown", env=paper_car())
    assert loaded.expansion_settings == growth and loaded.kernel_settings == model.kernel_settings
    for name, tensor in model.policy.state_dict().items():
        np.testing.assert_array_equal(tensor.numpy(), loaded.policy.state_dict()[name].numpy(), err_msg=name)


def test_defaults_keep_the_papers_raw_scores():
    model = HFQL(paper_car(), **GROWN)
    assert model.kernel_settings.raw_score_decay == 1.0
    assert make_growth("variance", "all", "bspline", 10) == make_growth(VARIANCE, 0, BSPLINE, 10)


# --- when splits happen -------------------------------------------------------------------------


class RulesPerStep(BaseCallback):
    """(episodes finished, rules) after every step."""

    def __init__(self):
        super().__init__()
        self.rows: list[tuple[int, int]] = []

    def _on_step(self) -> bool:
        self.rows.append((self.model._episode_num, self.model.n_rules))
        return True


def _growth_moments(kwargs) -> tuple[list[int], bool]:
    """Episodes at whose start the rule count changed, and whether it changed mid-episode."""
    record = RulesPerStep()
    HFQL(paper_car(), **dict(GROWN, **kwargs)).learn(4000, callback=record)
    rows = np.array(record.rows)
    grew = np.flatnonzero(np.diff(rows[:, 1]) != 0) + 1
    episode_starts = [int(rows[i, 0]) for i in grew if rows[i, 0] != rows[i - 1, 0]]
    mid_episode = any(rows[i, 0] == rows[i - 1, 0] for i in grew)
    return episode_starts, mid_episode


def test_split_interval_splits_only_at_every_kth_episode_start():
    starts, mid_episode = _growth_moments(dict(split_interval=7))
    assert starts and not mid_episode
    assert all(episode % 7 == 0 for episode in starts)  # specialise ran before these episodes only


def test_split_timing_step_splits_during_episodes():
    _, mid_episode = _growth_moments(dict(split_timing="step"))
    assert mid_episode
    _, mid_episode = _growth_moments(dict(split_timing="episode"))
    assert not mid_episode


def _rule_history(kwargs) -> list[tuple[int, int]]:
    record = RulesPerStep()
    HFQL(paper_car(), **dict(GROWN, **kwargs)).learn(4000, callback=record)
    return record.rows


def test_split_maturity_is_implied_by_the_variance_policy_and_delays_td_error():
    """eq. 7's raw scores start only once a rule converged (Algorithm 2), and eq. 9's estimate only
    rises, so a rule the variance policy may split is already mature: the option changes nothing
    there (as Table I's growth rows measure) and delays the splits of the other policies."""
    assert _rule_history(dict(split_maturity=True)) == _rule_history(dict(split_maturity=False))
    eager = _rule_history(dict(expansion_policy="td_error", split_maturity=False))
    mature = _rule_history(dict(expansion_policy="td_error", split_maturity=True))
    first_split = [
        next(step for step, (_, rules) in enumerate(rows) if rules > rows[0][1]) for rows in (eager, mature)
    ]
    assert first_split[0] < first_split[1]


def test_growth_due_counts_episodes_from_zero():
    growth = make_growth(interval=4)
    assert [growth_due(growth, e) for e in range(6)] == [True, False, False, False, True, False]


# --- the margin's median and the forgotten raw scores --------------------------------------------


@settings(deadline=None, max_examples=60)
@given(st.lists(st.floats(0.0, 100.0), min_size=1, max_size=60))
def test_median_of_is_numpys_median(values):
    array = np.array(values)
    assert median_of(array.copy(), len(values)) == pytest.approx(float(np.median(array)), abs=1e-12)


@settings(deadline=None, max_examples=60)
@given(st.lists(st.floats(-20.0, 20.0), min_size=1, max_size=50), st.sampled_from([1.0, 0.99, 0.9, 0.5]))
def test_forgotten_raw_scores_give_the_weighted_sd(values, keep):
    """n, sum and sum of squares, each decayed by keep per new sample: the SD of eq. 7 with
    weights keep**age, i.e. np.sqrt(np.cov(values, aweights=...)) with the biased estimator."""
    raw = np.zeros((1, 1, 3))
    for v in values:
        raw[0, 0] = keep * raw[0, 0] + [1.0, v, v * v]
    weights = keep ** np.arange(len(values))[::-1]
    mean = np.average(values, weights=weights)
    expected = np.sqrt(np.average((np.array(values) - mean) ** 2, weights=weights))
    if weights.sum() >= 1.0:
        assert raw_score_sd(raw, 0, 0) == pytest.approx(expected, abs=1e-6 * (1 + np.abs(values).max()))
    assert raw[0, 0, 0] <= len(values)  # the weighted count never exceeds the samples gathered


def test_a_window_bounds_the_sample_count_and_learn_uses_it():
    model = HFQL(paper_car(), **dict(GROWN, raw_score_window=20, min_samples=3, convergence_tolerance=0.9))
    model.learn(3000)
    n = model.policy.learner.raw_scores[..., 0]
    assert n.max() > 5.0 and n.max() < 20.0  # 1 + keep + keep^2 + ... < 1 / (1 - keep) = 20


# --- the match-set index ----------------------------------------------------------------------------


def test_indexed_and_descended_match_sets_agree_on_a_grown_rule_base():
    model = HFQL(paper_car(), **dict(GROWN, max_rules=100, min_samples=2)).learn(6000)
    policy = model.policy
    rb = policy.rulebase
    assert model.n_rules > 40 and rb.index_valid[0] == 1
    obs = np.random.default_rng(0).uniform(policy.obs_low.numpy(), policy.obs_high.numpy(), (300, 2))
    indexed = policy.act(obs, 0.0)
    rb.index_valid[0] = 0  # the descent, as when the index overflows
    try:
        descended = policy.act(obs, 0.0)
    finally:
        rb.index_valid[0] = 1
    np.testing.assert_allclose(indexed, descended, atol=1e-12)
    for x in obs[:50]:
        mu = memberships_reference(x, rb)
        found = np.flatnonzero(mu > 0)
        cell_rules = rb.cell_rules[rb.cell_start[_cell(rb, x)] : rb.cell_start[_cell(rb, x) + 1]]
        assert set(found.tolist()) <= set(cell_rules.tolist())


def _cell(rb, x):
    t = np.clip((x - rb.obs_low) * (rb.lattice_high / (rb.obs_high - rb.obs_low)), 0.0, rb.lattice_high)
    m = np.minimum((t * rb.cell_scale).astype(np.int64), rb.cell_shape - 1)
    return int((m * rb.cell_strides).sum())


def test_an_overflowing_index_falls_back_to_the_descent():
    model = HFQL(paper_car(), **dict(GROWN, max_rules=100, min_samples=2)).learn(4000)
    policy = model.policy
    obs = np.random.default_rng(1).uniform(policy.obs_low.numpy(), policy.obs_high.numpy(), (200, 2))
    expected = policy.act(obs, 0.0)
    small = policy.rulebase._replace(
        cell_rules=np.zeros(8, dtype=np.int64), index_valid=np.ones(1, dtype=np.int64)
    )
    assert not rebuild_index(small) and small.index_valid[0] == 0
    policy.rulebase = small
    np.testing.assert_allclose(policy.act(obs, 0.0), expected, atol=1e-12)


def test_copy_trained_rebuilds_the_index():
    grown = HFQL(paper_car(), **dict(GROWN, max_rules=60, min_samples=2)).learn(4000)
    fresh = HFQL(paper_car(), **dict(GROWN, max_rules=60, min_samples=2))
    fresh.policy.copy_trained({name: getattr(grown.policy, name).numpy() for name in TRAINED_BUFFERS})
    obs = np.random.default_rng(2).uniform(-1.0, 0.4, (100, 2)) * [1.0, 0.05]
    np.testing.assert_array_equal(fresh.policy.act(obs, 0.0), grown.policy.act(obs, 0.0))
    a, b = fresh.policy.rulebase, grown.policy.rulebase
    np.testing.assert_array_equal(a.cell_start, b.cell_start)
    used = int(b.cell_start[-1])
    np.testing.assert_array_equal(a.cell_rules[:used], b.cell_rules[:used])


# --- the greedy test and the growth log of the engine -----------------------------------------------


def _reference_test(action: float, points: np.ndarray, max_steps: int) -> tuple[float, float, float]:
    """Constant-action runs from each point: mean steps to the goal, share reaching it, share
    whose summed reward is > 0."""
    reached, positive, steps = 0, 0, 0
    for position, velocity in points:
        total = 0.0
        for step in range(max_steps):
            position, velocity, reward, terminated = mountain_car_step(max(position, -1.2), velocity, action)
            total += reward
            if terminated:
                reached += 1
                steps += step + 1
                break
        positive += total > 0.0
    return steps / max(reached, 1), reached / len(points), positive / len(points)


@pytest.mark.parametrize("push", [0, 2])  # candidate -1 or +1 greedy everywhere
def test_greedy_test_reports_both_completion_readings(push):
    model = HFQL(paper_car(), membership="triangular", grid=4, q_init=0.0, seed=0)
    policy = model.policy
    policy.learner.q[:, push] = 1.0
    points = grid_points(10)
    ws = model._workspace_for(1)
    got = greedy_test(
        policy.rulebase, policy.learner, ws, policy.centres_np, points, 400, np.zeros(2), np.zeros(1)
    )
    expected = _reference_test(policy.centres_np[push, 0], points, 400)
    assert got[1:] == pytest.approx(expected[1:])
    if expected[1] > 0:
        assert got[0] == pytest.approx(expected[0])
    assert got[2] <= got[1]  # a positive summed reward needs the goal
    if push == 2:
        assert got[2] < got[1]  # some starts reach the goal only after hitting the wall


def test_engine_logs_what_growth_did():
    starts = np.stack([random_starts(np.random.default_rng(0), 30)] * 3)
    kwargs = dict(membership="triangular", grid=3, max_rules=25, min_samples=3, learning_rate=0.1, q_init=0.0)
    result = run_batch(
        dict(kwargs, split_interval=4), starts, np.arange(3), 0.1, grid_points(3), max_episode_steps=800
    )
    n = result.arrays["counts"][:, N_NODES]
    for lane in range(3):
        inner = (result.arrays["alive"][lane, : n[lane]] == 0).sum()
        assert result.n_splits[lane] == inner
        assert result.first_split[lane] % 4 == 0 and result.last_split[lane] % 4 == 0
        assert 0 < result.first_split[lane] <= result.last_split[lane] < 30
        if result.n_rules[lane] == 25:
            assert result.budget_full[lane]
    assert (result.positive <= result.completed).all()
    uniform = run_batch(
        dict(kwargs, max_rules=None), starts, np.arange(3), 0.1, grid_points(3), max_episode_steps=800
    )
    assert (
        (uniform.n_splits == 0).all() and (uniform.first_split == -1).all() and not uniform.budget_full.any()
    )


# --- split_dims="action" --------------------------------------------------------------------------


@pytest.mark.parametrize("switching_dim", [0, 1])
def test_action_split_halves_the_dimension_along_which_the_greedy_action_switches(switching_dim):
    from gymnasium import spaces

    from sb3_hfql.learning.expansion import SPLIT_ACTION, split_rule
    from sb3_hfql.policies import FuzzyQPolicy
    from sb3_hfql.rulebase.geometry import UNIT

    box = spaces.Box(-1.0, 1.0, (2,), dtype=np.float64)
    policy = FuzzyQPolicy(box, spaces.Box(-1.0, 1.0, (1,)), grid=3, max_rules=40, action_centres=3)
    q = policy.learner.q
    for root in range(9):
        along = (root // 3, root % 3)[switching_dim]  # C order: dimension 0 is the outer index
        q[root] = 0.0
        q[root, along] = 1.0  # greedy action 0, 1, 2 along the switching dimension
    growth = make_growth(split_mode=SPLIT_ACTION, max_rules=40)
    assert split_rule(policy.rulebase, policy.learner, 4, growth, policy.predict_workspace)
    rb = policy.rulebase
    children = rb.child_index[rb.child_start[4] : rb.child_start[4] + rb.child_count[4]]
    expected = np.array([UNIT, UNIT])
    expected[switching_dim] = UNIT / 2
    np.testing.assert_array_equal(rb.width[children], np.broadcast_to(expected, (3, 2)))
    q[:9] = 1.0  # no switching anywhere: the coarsest dimension, the lowest index on ties
    assert split_rule(policy.rulebase, policy.learner, 1, growth, policy.predict_workspace)
    children = rb.child_index[rb.child_start[1] : rb.child_start[1] + rb.child_count[1]]
    assert (rb.width[children, 0] == UNIT / 2).all() and (rb.width[children, 1] == UNIT).all()


def test_step_timing_considers_only_the_rules_the_update_touched():
    from sb3_hfql.learning.expansion import specialise, specialise_matched
    from sb3_hfql.learning.kernels import TD_ERROR, VISITS

    model = HFQL(paper_car(), **dict(GROWN, expansion_policy="td_error", min_samples=0))
    policy = model.policy
    ws = model._workspace_for(1)
    stats = policy.learner.rule_stats
    stats[:4, VISITS] = 10.0
    stats[:4, TD_ERROR] = [0.1, 0.9, 0.3, 0.2]  # rule 1 is the best of all
    ws.m1_rules[0, :2] = [2, 3]  # the update touched rules 2 and 3 only
    ws.m1_count[0] = 2
    assert specialise_matched(policy.rulebase, policy.learner, model.expansion_settings, ws) == 1
    assert policy.rulebase.alive[:4].tolist() == [1, 1, 0, 1]  # the best of the touched rules
    assert specialise(policy.rulebase, policy.learner, model.expansion_settings, ws) == 1
    assert policy.rulebase.alive[1] == 0  # at an episode's start: the best of all
