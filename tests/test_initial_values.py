"""q_init's default past two inputs: the value of the env's median reward (sb3_hfql.initial_values)."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

from sb3_hfql import HFQL
from sb3_hfql.initial_values import REWARD_STEPS, reward_q_init


class RewardEnv(gym.Env):
    """``n_inputs`` inputs in [-2, 2] (taking values in [-1, 1]), two actions, a constant ``reward`` a step, 20-step episodes;
    counts its steps."""

    def __init__(self, n_inputs: int = 3, reward: float = -1.0) -> None:
        self.observation_space = gym.spaces.Box(-2.0, 2.0, (n_inputs,), np.float32)  # no angle candidates
        self.action_space = gym.spaces.Discrete(2)
        self.reward, self.steps, self.t = reward, 0, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-1, 1, self.observation_space.shape).astype(np.float32), {}

    def step(self, action):
        self.steps += 1
        self.t += 1
        obs = self.np_random.uniform(-1, 1, self.observation_space.shape).astype(np.float32)
        return obs, self.reward, False, self.t >= 20, {}


def test_reward_q_init_is_the_median_reward_forever_within_0_and_100():
    assert reward_q_init(np.ones(7), 0.99) == 100.0  # exactly: 1 / (1 - 0.99) is 99.99999999999991
    assert reward_q_init(np.array([0.25, 0.25, -5.0]), 0.99) == 25.0
    assert reward_q_init(-np.ones(3), 0.99) == 0.0  # a cost a step: what ending the episode is worth
    assert reward_q_init(np.full(3, 9.0), 0.99) == 100.0  # never above the continuous default
    assert reward_q_init(np.array([3.0, 1e308]), 0.0) == 100.0
    assert reward_q_init(np.array([0.5, np.nan, np.inf, 0.5]), 0.5) == 1.0  # NaN and inf left out
    with pytest.raises(ValueError, match=r"every reward of the random rollout was NaN or infinite.*q_init="):
        reward_q_init(np.array([np.nan, -np.inf]), 0.99)


@pytest.mark.parametrize("reward,expected", [(-1.0, 0.0), (0.25, 25.0), (2.0, 100.0)])
def test_past_two_inputs_the_default_follows_the_rewards_and_learns_as_if_given(reward, expected):
    env = RewardEnv(3, reward)
    model = HFQL(env, seed=1)
    assert env.steps == REWARD_STEPS and model.q_init == pytest.approx(expected, abs=1e-9)
    assert float(model.policy.q.max()) == pytest.approx(expected, abs=1e-9)
    given = HFQL(RewardEnv(3, reward), seed=1, q_init=model.q_init)
    model.learn(300)
    given.learn(300)
    np.testing.assert_array_equal(model.policy.q.numpy(), given.policy.q.numpy())


class NoisyRewardEnv(RewardEnv):
    """RewardEnv with a reward drawn from the env's own generator each step: its median moves with
    the rollout's draws."""

    def step(self, action):
        obs, _, terminated, truncated, info = super().step(action)
        return obs, float(self.np_random.uniform(0.0, 0.5) + 0.1 * action), terminated, truncated, info


def test_a_seeded_model_chooses_the_same_q_init_every_time_and_learns_as_if_given():
    """The rollout is seeded by the model's seed (the env's resets and the action space's draws),
    so the same seed gives the same q_init, and training then starts from the seeds as before."""
    chosen = [HFQL(NoisyRewardEnv(), seed=seed).q_init for seed in (3, 3, 4)]
    assert chosen[0] == chosen[1] != chosen[2]
    assert 0.0 < chosen[0] < 100.0  # a median reward between 0.05 and 0.5 a step, forever at 0.99
    model, given = HFQL(NoisyRewardEnv(), seed=3), HFQL(NoisyRewardEnv(), seed=3, q_init=chosen[0])
    model.learn(300)
    given.learn(300)
    np.testing.assert_array_equal(model.policy.q.numpy(), given.policy.q.numpy())


def test_no_rollout_up_to_two_inputs_for_a_given_q_init_or_a_table():
    two = RewardEnv(2, -1.0)
    assert HFQL(two).q_init == 100.0 and two.steps == 0  # the mountain cars' optimistic default
    given = RewardEnv(3, -1.0)
    assert HFQL(given, q_init=5.0).q_init == 5.0 and given.steps == 0
    assert HFQL("FrozenLake-v1").q_init == 1.0  # a table's default
    assert HFQL("Pendulum-v1").q_init == 100.0  # (cos, sin) read as one angle: two inputs
    assert HFQL("CartPole-v1").q_init == 100.0  # +1 a step: what its defaults always started from
    assert HFQL("Acrobot-v1").q_init == 0.0  # -1 a step


def test_saves_copies_and_loads_keep_the_chosen_q_init_without_a_rollout(tmp_path):
    model = HFQL(RewardEnv(4, -1.0), seed=0)
    assert model.q_init == 0.0
    model.save(tmp_path / "model.zip")
    env = RewardEnv(4, 3.0)  # a reward the choice would make 100 from
    loaded = HFQL.load(tmp_path / "model.zip", env=env)
    assert loaded.q_init == 0.0 and env.steps == 0
    assert HFQL.load(tmp_path / "model.zip").q_init == 0.0
    assert copy.deepcopy(model).q_init == 0.0


def test_bad_rewards_and_over_budget_rule_bases_are_refused_before_or_by_the_rollout(capsys):
    with pytest.raises(ValueError, match=r"q_init could not be chosen: every reward .* pass q_init="):
        HFQL(RewardEnv(3, np.nan))
    assert HFQL(RewardEnv(3, np.nan), q_init=0.0).q_init == 0.0  # a q_init given: never looked
    env = RewardEnv(3, -1.0)
    with pytest.raises(ValueError, match="would need .* above the limit"):
        HFQL(env, max_rules=None, grid=2000)
    assert env.steps == 0
    HFQL(RewardEnv(3, -1.0), verbose=1)
    assert "HFQL: q_init 0 from the rewards of random steps" in capsys.readouterr().out


def test_a_long_rollout_says_so_once(monkeypatch, capsys):
    import sb3_hfql.hfql

    monkeypatch.setattr(sb3_hfql.hfql, "NOTICE_AFTER_SECONDS", 0.0)
    HFQL(RewardEnv(3, -1.0), seed=0)
    err = capsys.readouterr().err
    assert err.count("HFQL: choosing q_init from the rewards of 500 random steps") == 1
    assert "pass q_init=<number> to skip this rollout" in err


@pytest.mark.parametrize("training", [True, False])
def test_the_rollout_leaves_a_vec_normalize_s_statistics_and_training_flag_as_they_were(training):
    """A VecNormalize's running statistics (perhaps loaded from a file) are the user's: the rollouts
    HFQL takes at construction (q_init's, the angle detection's) step it with ``training`` off."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    env = VecNormalize(make_vec_env(lambda: RewardEnv(reward=2.0), n_envs=2, seed=0), training=training)
    env.reset()
    env.step(np.array([0, 1]))  # some statistics of its own before the model is built
    before = copy.deepcopy((env.obs_rms, env.ret_rms))
    model = HFQL(env, seed=0)
    assert model.q_init > 0.0  # the rollout ran and saw the (normalised) positive rewards
    assert env.training is training
    for old, new in zip(before, (env.obs_rms, env.ret_rms), strict=True):
        assert new.count == old.count
        np.testing.assert_array_equal(new.mean, old.mean)
        np.testing.assert_array_equal(new.var, old.var)
    if training:  # and it learns on as the user set it up: learn() updates the statistics
        model.learn(50)
        assert env.obs_rms.count > before[0].count
