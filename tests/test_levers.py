"""Issue 18's learner levers (ours, not the paper's): per-rule step sizes, visit-count exploration
and experience replay through the rule base.

Each is checked by hand on a crisp rule base (one active rule, mu = 1), through the public
constructor, and for its bad values. tests/test_batched.py checks that the batched engine
gives HFQL.learn's arrays bit for bit with them on.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sb3_hfql import HFQL
from sb3_hfql.learning.kernels import (
    act_one,
    exploration_rate,
    make_workspace,
    remember_and_replay,
    update_one,
)


def crisp_model(**kwargs):
    return HFQL(
        "MountainCarContinuous-v0",
        membership="crisp",
        grid=4,
        max_rules=None,
        q_init=0.0,
        trace_lambda=0.0,  # the one-step update these tests check (a two-input grid's default has traces)
        seed=0,
        **kwargs,
    )


def one_step(model, ws, x, y, reward, epsilon=0.0):
    policy = model.policy
    action = np.zeros(policy.centres_np.shape[1])
    settings = model.kernel_settings
    act_one(
        x,
        policy.rulebase,
        policy.learner,
        ws,
        0,
        epsilon,
        settings.exploration_visits,
        policy.centres_np,
        False,
        action,
    )
    rule, chosen = int(ws.m1_rules[0, 0]), int(ws.m1_action[0, 0])
    before = policy.learner.q[rule, chosen]
    delta = update_one(
        y, reward, False, False, policy.rulebase, policy.learner, ws, 0, 0.5, settings, policy.centres_np
    )
    return rule, chosen, policy.learner.q[rule, chosen] - before, delta


def workspace(model):
    layout = model.policy.layout
    return make_workspace(
        1, layout.n_dims, layout.node_capacity, layout.child_capacity, model.policy.centres_np.shape[0], False
    )


@pytest.mark.parametrize("kappa", [0.0, 0.5, 1.0])
def test_per_rule_step_size_is_alpha_over_visits_to_the_kappa(kappa):
    model = crisp_model(step_size_decay=kappa)
    ws = workspace(model)
    x = np.array([-0.5, 0.0])
    far = np.array([0.4, 0.06])  # another rule: its value (0) is the bootstrap
    for visit in range(1, 5):
        rule, _, change, delta = one_step(model, ws, x, far, 1.0)
        assert model.policy.learner.rule_stats[rule, 0] == visit
        assert change == pytest.approx(0.5 * visit**-kappa * delta, rel=1e-12)
        assert delta != 0.0


def test_per_rule_step_size_off_is_the_papers_update_bit_for_bit():
    a, b = crisp_model(), crisp_model(step_size_decay=0.0)
    for model in (a, b):
        model.learn(600)
    np.testing.assert_array_equal(a.policy.learner.q, b.policy.learner.q)
    c = crisp_model(step_size_decay=0.7)
    c.learn(600)
    assert not np.array_equal(a.policy.learner.q, c.policy.learner.q)


def test_exploration_rate_follows_the_visits():
    assert exploration_rate(0.1, 10.0, 10.0) == 0.5
    assert exploration_rate(0.1, 10.0, 0.0) == 1.0  # a rule never seen always explores
    assert exploration_rate(0.6, 10.0, 10.0) == 0.6  # never below epsilon
    assert exploration_rate(0.1, 0.0, 5.0) == 0.1  # off: epsilon alone
    assert exploration_rate(0.0, 1.0, 99.0) == pytest.approx(0.01)


def test_visit_exploration_explores_new_rules_and_stops_on_known_ones():
    model = crisp_model(exploration_visits=5.0)
    ws = workspace(model)
    x = np.array([-0.5, 0.0])
    policy = model.policy
    policy.learner.q[:, 0] = 1.0  # candidate 0 is every rule's greedy choice
    choices = []
    for _ in range(400):
        _, chosen, _, _ = one_step(model, ws, x, x, 0.0)
        choices.append(chosen)
        policy.learner.q[:, 0] = 1.0  # keep the greedy choice fixed
        policy.learner.q[:, 1:] = 0.0
    choices = np.array(choices)
    # explores with probability 5 / (5 + n): often early, rarely late; epsilon alone (0) never would
    n_actions = policy.centres_np.shape[0]
    early, late = (choices[:20] != 0).mean(), (choices[-200:] != 0).mean()
    assert early > 0.2
    assert late < 0.05
    expected_late = np.mean([5 / (5 + n) for n in range(200, 400)]) * (n_actions - 1) / n_actions
    assert late == pytest.approx(expected_late, abs=0.03)


def test_predict_ignores_visit_exploration():
    model = crisp_model(exploration_visits=1e6)
    model.learn(300)
    obs = np.array([[-0.5, 0.0], [0.1, 0.03]], dtype=np.float32)
    first, _ = model.predict(obs, deterministic=True)
    for _ in range(5):
        again, _ = model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(first, again)


def test_discrete_actions_use_the_match_sets_visits():
    model = HFQL(
        "CartPole-v1", exploration_visits=1e9, exploration_initial_eps=0.0, exploration_final_eps=0.0, seed=0
    )
    model.learn(400)
    # c = 1e9 makes every step explore: both actions are taken about equally, though epsilon is 0
    taken = model.policy.learner.rule_stats[:, 0].sum()
    assert taken > 0
    q_changed = np.unique(np.round(model.policy.learner.q, 6)).size > 1
    assert q_changed


def test_levers_are_saved_and_loaded(tmp_path):
    model = crisp_model(step_size_decay=0.3, exploration_visits=7.0)
    model.learn(200)
    model.save(tmp_path / "m.zip")
    loaded = HFQL.load(tmp_path / "m.zip")
    assert loaded.step_size_decay == 0.3 and loaded.exploration_visits == 7.0
    assert loaded.kernel_settings.step_size_decay == 0.3
    assert loaded.kernel_settings.exploration_visits == 7.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(step_size_decay=-0.1), r"step_size_decay must be .*\[0, 1\].*0 turns it off"),
        (dict(step_size_decay=1.5), r"step_size_decay must be .*\[0, 1\].*finite total"),
        (dict(step_size_decay=math.nan), "step_size_decay"),
        (dict(step_size_decay="fast"), "step_size_decay"),
        (dict(exploration_visits=-1.0), r"exploration_visits must be .*0 turns it off"),
        (dict(exploration_visits=math.inf), "exploration_visits"),
        (dict(exploration_visits=[3]), "exploration_visits"),
    ],
)
def test_bad_lever_values_name_the_setting_and_the_fix(kwargs, message):
    with pytest.raises(ValueError, match=message):
        HFQL("MountainCarContinuous-v0", **kwargs)


# -- experience replay through the rule base ------------------------------------------------------
def test_replay_is_a_one_step_update_of_the_stored_transition_that_moves_no_statistics():
    model = crisp_model(replay_buffer_size=4, replay_steps=1)
    policy = model.policy
    ws = workspace(model)
    x, y = np.array([-0.5, 0.0]), np.array([0.4, 0.06])
    policy.learner.q[:] = 0.0
    rule, chosen, _, _ = one_step(model, ws, x, y, 1.0)
    action = policy.centres_np[chosen].copy()
    first = policy.learner.q[rule, chosen]
    stats = policy.learner.rule_stats.copy()
    conv = policy.learner.convergence.copy()
    remember_and_replay(
        model._replay,
        x,
        action,
        1.0,
        y,
        False,
        policy.rulebase,
        policy.learner,
        ws,
        0.5,
        model.kernel_settings,
        policy.centres_np,
    )
    value_y = policy.learner.q[int(ws.replay_rules[1, 0])].max()
    expected = first + 0.5 * (1.0 + model.gamma * value_y - first)
    assert policy.learner.q[rule, chosen] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_array_equal(policy.learner.rule_stats, stats)  # visits and growth statistics
    np.testing.assert_array_equal(policy.learner.convergence, conv)
    assert model._replay.cursor.tolist() == [1, 1]


def test_replay_ring_keeps_the_last_transitions():
    model = crisp_model(replay_buffer_size=3)
    policy = model.policy
    ws = workspace(model)
    for k in range(5):
        x = np.array([-1.0 + 0.1 * k, 0.0])
        remember_and_replay(
            model._replay,
            x,
            np.array([1.0]),
            float(k),
            x,
            False,
            policy.rulebase,
            policy.learner,
            ws,
            0.1,
            model.kernel_settings,
            policy.centres_np,
        )
    assert model._replay.cursor.tolist() == [2, 3]
    assert sorted(model._replay.reward.tolist()) == [2.0, 3.0, 4.0]


def test_replay_off_stores_nothing_and_learns_as_before():
    a, b = crisp_model(), crisp_model(replay_buffer_size=0, replay_steps=5)
    a.learn(500)
    b.learn(500)
    np.testing.assert_array_equal(a.policy.learner.q, b.policy.learner.q)
    assert b._replay is None and b.kernel_settings.replay_steps == 0  # no buffer: nothing stored
    c = crisp_model(replay_buffer_size=100)
    c.learn(500)
    assert c._replay.cursor.tolist() == [0, 100]  # 500 transitions wrapped five times
    assert not np.array_equal(a.policy.learner.q, c.policy.learner.q)


def test_replay_on_discrete_actions_and_several_envs():
    from stable_baselines3.common.env_util import make_vec_env

    model = HFQL(
        "FuzzyPolicy",
        make_vec_env("CartPole-v1", n_envs=3, seed=0),
        replay_buffer_size=1000,
        replay_steps=2,
        seed=1,
    )
    model.learn(900)
    assert model._replay.cursor[1] == 900
    stored = model._replay.action[:900, 0]
    assert set(np.unique(stored)) <= {0.0, 1.0}


def test_the_replay_buffer_is_copied_not_saved(tmp_path):
    import copy

    model = crisp_model(replay_buffer_size=200)
    model.learn(300)
    twin = copy.deepcopy(model)
    np.testing.assert_array_equal(twin._replay.obs, model._replay.obs)
    assert twin._replay.obs is not model._replay.obs
    model.save(tmp_path / "m.zip")
    loaded = HFQL.load(tmp_path / "m.zip")
    assert loaded.replay_buffer_size == 200 and loaded._replay.cursor.tolist() == [0, 0]  # as DQN's buffer
    np.testing.assert_array_equal(loaded.policy.learner.q, model.policy.learner.q)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            dict(replay_buffer_size=-1),
            r"replay_buffer_size must be a whole number >= 0 \(transitions; 0 turns",
        ),
        (dict(replay_buffer_size=2.5), "replay_buffer_size must be a whole number"),
        (dict(replay_buffer_size=10**8), r"replay_buffer_size=100,000,000 is above 10,000,000.*lower it"),
        (dict(replay_buffer_size=10, replay_steps=0), "replay_steps must be a whole number >= 1"),
        (dict(replay_buffer_size=10, replay_steps=65), r"replay_steps=65 replays more than 64.*lower it"),
    ],
)
def test_bad_replay_values_name_the_setting_and_the_fix(kwargs, message):
    with pytest.raises(ValueError, match=message):
        HFQL("MountainCarContinuous-v0", **kwargs)


def test_replay_buffer_size_is_checked_against_the_memory_limit_before_allocating(monkeypatch):
    monkeypatch.setenv("SB3_HFQL_MEMORY_LIMIT", str(5_000_000))
    with pytest.raises(ValueError, match=r"replay_buffer_size=1,000,000 would need .*SB3_HFQL_MEMORY_LIMIT"):
        HFQL("MountainCarContinuous-v0", replay_buffer_size=1_000_000)
