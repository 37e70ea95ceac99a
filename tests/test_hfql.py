"""HFQL as a Stable-Baselines3 algorithm: run, spaces, learning, SB3 integration, save/load, errors.

Follows sb3-contrib's tests (test_run.py, test_save_load.py, test_spaces.py) with small step counts.
"""

from __future__ import annotations

import copy
import csv
import io
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import BadValueEnv, OneStepEnv, Point2DEnv, SpacesEnv
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CheckpointCallback,
    EvalCallback,
    StopTrainingOnMaxEpisodes,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL, VARIANTS, FuzzyPolicy, FuzzyQPolicy
from sb3_hfql.spaces import bounds_to_partition

CARTPOLE_BOUNDS = ([-2.4, -3.0, -0.21, -3.5], [2.4, 3.0, 0.21, 3.5])
PAPER_CAR = "sb3_hfql/PaperMountainCar-v0"


def paper_car(max_episode_steps: int = 100) -> gym.Env:
    return gym.make(PAPER_CAR, max_episode_steps=max_episode_steps)


def cartpole_model(**kwargs) -> HFQL:
    kwargs.setdefault("grid", 3)
    kwargs.setdefault("max_rules", None)  # a uniform fuzzy grid (the default past two inputs grows)
    return HFQL("FuzzyPolicy", "CartPole-v1", observation_bounds=CARTPOLE_BOUNDS, **kwargs)


def sample_obs(model: HFQL, n: int = 200, seed: int = 0) -> np.ndarray:
    space = model.observation_space
    rng = np.random.default_rng(seed)
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    return rng.uniform(low, high, size=(n, *space.shape)).astype(space.dtype)


class RecordRules(BaseCallback):
    def __init__(self):
        super().__init__()
        self.history: list[int] = []

    def _on_step(self) -> bool:
        self.history.append(self.model.n_rules)
        return True


# -- run: call forms, policy, variants --------------------------------------------------------------
def test_call_forms_and_policy_class():
    for model in (
        HFQL("MountainCarContinuous-v0", seed=0),
        HFQL("FuzzyPolicy", "MountainCarContinuous-v0", seed=0),
        HFQL(FuzzyQPolicy, gym.make("MountainCarContinuous-v0"), seed=0),
        HFQL(gym.make("MountainCarContinuous-v0"), seed=0),
    ):
        assert type(model.policy) is FuzzyQPolicy
        assert model.env is not None and model.env.num_envs == 1
        model.learn(300)
        assert model.num_timesteps == 300
    assert FuzzyPolicy is FuzzyQPolicy

    class MyPolicy(FuzzyQPolicy):
        pass

    assert type(HFQL(MyPolicy, "MountainCar-v0").policy) is MyPolicy
    with pytest.raises(ValueError, match="policy must be one of"):
        HFQL("MlpPolicy", "MountainCar-v0")


@pytest.mark.parametrize("variant", ["QL", "FQL", "HQL", "HFQL"])
def test_variants(variant):
    model = HFQL("MountainCar-v0", variant=variant, seed=0)
    assert model.membership == VARIANTS[variant]["membership"]
    hierarchical = variant in ("HQL", "HFQL")
    assert model.max_rules == (25 if hierarchical else None)
    assert model.n_rules == (4 if hierarchical else 49)  # default grid 2 (hierarchical) or 7
    model.learn(1000)
    assert model.n_rules == 49 if not hierarchical else 4 <= model.n_rules <= 25

    # The same settings spelled out give the same model (up to two inputs a variant learns by the
    # paper's update on the grid 0.2 used; HFQL's own default grid is finer and has traces).
    same = HFQL(
        "MountainCar-v0",
        membership=VARIANTS[variant]["membership"],
        max_rules=25 if hierarchical else None,
        seed=0,
        **({} if hierarchical else dict(grid=7, trace_lambda=0.0)),
    )
    same.learn(1000)
    assert th.equal(model.policy.q, same.policy.q)
    assert model.n_rules == same.n_rules


@pytest.mark.parametrize("membership", ["crisp", "triangular"])
def test_uniform_grid_has_prod_rules(membership):
    model = HFQL("MountainCar-v0", membership=membership, grid=(3, 5))
    assert model.n_rules == 15
    model.learn(500)
    assert model.n_rules == 15
    assert model.specialise() == 0  # a uniform rule base never splits


@pytest.mark.parametrize("variant,max_rules", [("HFQL", 16), ("HQL", 16), ("HFQL", 17)])
def test_hierarchical_grows_within_budget(variant, max_rules):
    model = HFQL(paper_car(), variant=variant, max_rules=max_rules, min_samples=5, seed=0)
    assert model.n_rules == 4
    record = RecordRules()
    model.learn(5000, callback=record)
    assert model._episode_num >= 40
    history = np.array(record.history)
    assert (np.diff(history) >= 0).all()
    assert history.max() <= max_rules
    assert model.n_rules > 4
    assert model.n_rules >= max_rules - 3  # it fills the budget given enough episodes


# -- spaces ---------------------------------------------------------------------------------------
def test_box_discrete_and_box_actions():
    model = HFQL("MountainCarContinuous-v0", seed=0).learn(500)  # bounded Box obs, 1-D Box action
    assert model.policy.n_actions == 3 and not model.policy.discrete
    model = HFQL("MountainCar-v0", seed=0).learn(500)  # Discrete action
    assert model.policy.n_actions == 3 and model.policy.discrete
    model = HFQL(Point2DEnv(), seed=0).learn(500)  # 2-D Box action: 3 x 3 candidates
    assert model.policy.n_actions == 9
    assert model.policy.candidate_actions.shape == (9, 2)
    model = HFQL(Point2DEnv(), action_centres=[2, [-0.5, 0.0, 0.5]]).learn(200)
    assert model.policy.n_actions == 6


def test_unbounded_inputs_are_measured_by_default(tmp_path):
    model = HFQL("CartPole-v1", seed=0)
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    space = model.observation_space
    np.testing.assert_allclose(low[[0, 2]], space.low[[0, 2]])  # finite space bounds are kept
    np.testing.assert_allclose(high[[0, 2]], space.high[[0, 2]])
    assert np.isfinite(low).all() and np.isfinite(high).all() and (high > low).all()
    assert model.measured_observation_bounds == (low.tolist(), high.tolist())
    model.learn(500)
    model.save(tmp_path / "m")
    loaded = HFQL.load(tmp_path / "m")  # no env: the measured box comes with the model
    np.testing.assert_array_equal(loaded.policy.obs_low.numpy(), low)
    obs = sample_obs(model)
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    exported = HFQL.from_export(model.export(tmp_path / "e")[0])
    np.testing.assert_array_equal(exported.policy.obs_high.numpy(), high)


class ThresholdEnv(gym.Env):
    """An input that climbs 0.1 a step; the fifth step ends the episode at 100.0, past the threshold,
    as a termination (``truncate=False``) or as a time limit (``truncate=True``)."""

    observation_space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float64)
    action_space = spaces.Discrete(2)

    def __init__(self, truncate: bool) -> None:
        self.truncate, self.t = truncate, 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1), {}

    def step(self, action):
        self.t += 1
        end = self.t == 5
        obs = np.array([100.0 if end else 0.1 * self.t])
        return obs, 1.0, end and not self.truncate, end and self.truncate, {}


@pytest.mark.parametrize("truncate", [False, True])
def test_clipping_counts_every_observation_read_but_a_terminated_episodes_last(truncate):
    # A terminated episode's last observation is never acted or bootstrapped from, so it is not
    # counted as clipped; a time limit's is bootstrapped from, so it is (1 transition in 5 here).
    model = HFQL(ThresholdEnv(truncate), observation_bounds=(-1.0, 1.0), seed=0)
    model.learn(2_500)
    assert model._clipped_fraction == (0.2 if truncate else 0.0)
    measured = HFQL(ThresholdEnv(truncate), seed=0)  # the warm-up counts both: 100.0 is inside
    assert measured.policy.obs_high.numpy()[0] > 100.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        measured.learn(2_500)
    assert measured._clipped_fraction == 0.0


def test_a_given_box_measures_its_infinite_entries_and_keeps_the_rest(tmp_path):
    # Give the ranges you know (a cart's rail, a termination angle), leave the rest to the warm-up.
    inf = np.inf
    default = HFQL("CartPole-v1", seed=0)  # measures the two velocities
    given = HFQL("CartPole-v1", observation_bounds=([-1.0, -inf, -0.2, -5.0], [1.0, inf, 0.2, inf]), seed=0)
    low, high = given.policy.obs_low.numpy(), given.policy.obs_high.numpy()
    np.testing.assert_array_equal(low[[0, 2, 3]], [-1.0, -0.2, -5.0])  # each finite side as given
    np.testing.assert_array_equal(high[[0, 2]], [1.0, 0.2])
    np.testing.assert_array_equal(low[1], default.policy.obs_low.numpy()[1])  # the same warm-up
    np.testing.assert_array_equal(high[[1, 3]], default.policy.obs_high.numpy()[[1, 3]])
    assert given.measured_observation_bounds == (low.tolist(), high.tolist())
    given.learn(300)
    given.save(tmp_path / "m")
    loaded = HFQL.load(tmp_path / "m")  # no env: the measured box comes with the model
    np.testing.assert_array_equal(loaded.policy.obs_low.numpy(), low)
    exported = HFQL.from_export(given.export(tmp_path / "e")[0])  # and goes with its exports
    np.testing.assert_array_equal(exported.policy.obs_high.numpy(), high)
    assert HFQL("CartPole-v1", observation_bounds=CARTPOLE_BOUNDS).measured_observation_bounds is None
    with pytest.raises(ValueError, match=r"observation_bounds unbounded on input\(s\) \[1\] needs an env"):
        bounds_to_partition(([-1.0, -inf], [1.0, 1.0]), spaces.Box(-inf, inf, shape=(2,)), None)
    with pytest.raises(ValueError, match=r"input\(s\) \[1\]: the given side and the measured one cross"):
        HFQL("CartPole-v1", observation_bounds=([-1.0, 50.0, -0.2, -5.0], [1.0, inf, 0.2, 5.0]))
    with pytest.raises(ValueError, match=r"observation_bounds high\[1\] must be a number, got nan"):
        HFQL("CartPole-v1", observation_bounds=([-1, -1, -1, -1], [1, np.nan, 1, 1]))


def test_measuring_bounds_keeps_runs_reproducible():
    first, second = (HFQL("CartPole-v1", seed=3).learn(1_000) for _ in range(2))
    np.testing.assert_array_equal(first.policy.q.numpy(), second.policy.q.numpy())
    assert (first.policy.q.numpy() != first.q_init).any()  # learning happened: equal, not untouched
    other = HFQL("CartPole-v1", seed=4).learn(1_000)
    assert not np.array_equal(first.policy.q.numpy(), other.policy.q.numpy())


def test_auto_bounds_measure_every_input_inside_the_space():
    model = HFQL("MountainCarContinuous-v0", observation_bounds="auto", seed=0)
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    space = model.observation_space
    assert (low >= space.low).all() and (high <= space.high).all()
    assert (high - low < space.high - space.low).any()  # random actions do not reach the whole box
    cartpole = HFQL("CartPole-v1", grid=3, observation_bounds="auto", seed=0)
    assert np.isfinite(cartpole.policy.obs_high.numpy()).all()


def test_vec_normalize_warns_with_the_space_bounds_and_works_with_auto():
    from stable_baselines3.common.vec_env import VecNormalize

    def normalised():
        return VecNormalize(make_vec_env("MountainCarContinuous-v0", n_envs=1, seed=0), norm_reward=False)

    model = HFQL(normalised(), seed=0)
    with pytest.warns(
        UserWarning,
        match=r"% of the last 2,000 observations fell outside .*the ranges the inputs really take \(an "
        r"infinite entry is measured .*observation_bounds='auto'",
    ):
        model.learn(4_000)
    assert model._clipped_fraction > 0.25
    auto = HFQL(normalised(), observation_bounds="auto", seed=0)
    np.testing.assert_array_equal(auto.policy.obs_low.numpy(), [-10.0, -10.0])  # -clip_obs
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        auto.learn(4_000)
    assert auto._clipped_fraction == 0.0


def test_clipped_fraction_is_logged_and_chosen_bounds_clip_quietly(tmp_path):
    model = HFQL(Point2DEnv(), observation_bounds=(-0.1, 0.1), seed=0)  # starts are uniform in +-0.8
    model.set_logger(configure(str(tmp_path), ["csv"]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # bounds the user chose may clip on purpose: no warning
        model.learn(5_000, log_interval=1)
    rows = list(csv.DictReader(open(tmp_path / "progress.csv")))
    assert max(float(row["train/clipped_fraction"]) for row in rows) > 0.05


BOX = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)


@pytest.mark.parametrize(
    "observation_space",
    [
        spaces.Dict({"a": BOX}),
        spaces.Box(0, 255, shape=(36, 36, 3), dtype=np.uint8),
        spaces.Box(-1.0, 1.0, shape=(3, 4), dtype=np.float32),
        spaces.Tuple((BOX, spaces.Discrete(2))),  # tabular spaces (tests/test_tabular.py) are accepted
    ],
)
def test_unsupported_observation_space(observation_space):
    with pytest.raises(ValueError, match="HFQL needs a 1-D Box observation space"):
        HFQL(SpacesEnv(observation_space, spaces.Discrete(2)))


@pytest.mark.parametrize(
    "action_space",
    [
        spaces.MultiDiscrete([2, 3]),
        spaces.MultiBinary(2),
        spaces.Box(-1.0, 1.0, shape=(2, 2), dtype=np.float32),
        spaces.Dict({"a": spaces.Discrete(2)}),
    ],
)
def test_unsupported_action_space(action_space):
    with pytest.raises(ValueError, match="HFQL supports Discrete and 1-D Box action spaces"):
        HFQL(SpacesEnv(BOX, action_space))


# -- learning -------------------------------------------------------------------------------------
def test_multiple_envs_and_seeded_determinism():
    def train(seed):
        env = make_vec_env("MountainCarContinuous-v0", n_envs=4, seed=seed)
        return HFQL(env, seed=seed).learn(2000)

    a, b, c = train(1), train(1), train(2)
    assert a.n_envs == 4 and a.num_timesteps == 2000
    assert not th.all(a.policy.q == a.q_init)
    assert th.equal(a.policy.q, b.policy.q)
    assert th.equal(a.policy.rng_state, b.policy.rng_state)
    assert not th.equal(a.policy.q, c.policy.q)


def _expected_q(q_init, alpha, gamma, steps, bootstrap):
    q = q_init
    for _ in range(steps):
        target = 1.0 + (gamma * q_init if bootstrap else 0.0)
        q += alpha * (target - q)
    return q


@pytest.mark.parametrize("truncate", [False, True])
def test_truncation_bootstraps_from_terminal_observation(truncate):
    """q of rule 0 follows eq. 6 exactly: truncation bootstraps from rule 1 (the terminal
    observation's rule, q_init), termination does not bootstrap at all."""
    q_init, alpha, gamma, steps = 4.0, 0.5, 0.5, 3
    model = HFQL(
        OneStepEnv(truncate),
        membership="crisp",
        grid=2,
        observation_bounds=(0.0, 1.0),
        q_init=q_init,
        learning_rate=alpha,
        gamma=gamma,
        exploration_initial_eps=0.0,
    )
    model.learn(steps)
    q = model.policy.q.numpy()
    assert q.shape == (2, 1)
    assert q[0, 0] == pytest.approx(_expected_q(q_init, alpha, gamma, steps, bootstrap=truncate))
    assert q[1, 0] == q_init  # the terminal observation's rule is never acted in
    # 4 -> 3.5 -> 3.25 -> 3.125 truncated; 4 -> 2.5 -> 1.75 -> 1.375 terminated
    assert q[0, 0] == pytest.approx(3.125 if truncate else 1.375)


def test_learning_rate_schedule():
    progress = []

    def schedule(remaining):
        progress.append(remaining)
        return 0.0

    model = HFQL(OneStepEnv(True), grid=2, observation_bounds=(0, 1), learning_rate=schedule)
    model.learn(10)
    assert th.all(model.policy.q == model.q_init)  # alpha = 0 learns nothing
    assert progress[0] == 1.0 and min(progress) < 0.2
    assert np.all(np.diff(progress) <= 0)

    model = HFQL(OneStepEnv(True), grid=2, observation_bounds=(0, 1), learning_rate=lambda _: 0.5, q_init=0.0)
    model.learn(10)
    assert not th.all(model.policy.q == model.q_init)


def test_optimistic_q_init_default():
    model = HFQL("MountainCarContinuous-v0")
    assert model.q_init == 100.0
    assert th.all(model.policy.q == 100.0)
    assert th.all(HFQL("MountainCarContinuous-v0", q_init=0.0).policy.q == 0.0)


# -- SB3 integration -------------------------------------------------------------------------------
@pytest.mark.parametrize("n_envs", [1, 4])
def test_callback_stops_training(n_envs):
    class StopAfter(BaseCallback):
        def _on_step(self) -> bool:
            return self.n_calls < 5

    model = HFQL(make_vec_env("MountainCar-v0", n_envs=n_envs))
    callback = StopAfter()
    model.learn(1000, callback=callback)
    assert callback.n_calls == 5
    assert model.num_timesteps == 5 * n_envs


@pytest.mark.parametrize("n_envs", [1, 3])
def test_callbacks_see_rollout_locals(n_envs):
    # SB3's StopTrainingOnMaxEpisodes reads self.locals["dones"], as user callbacks read infos/rewards.
    model = HFQL(make_vec_env("MountainCar-v0", n_envs=n_envs, env_kwargs={"max_episode_steps": 50}), seed=0)
    stop = StopTrainingOnMaxEpisodes(max_episodes=4)
    model.learn(100_000, callback=stop)
    assert model._episode_num >= 4 * n_envs and model.num_timesteps < 100_000
    for key in ("dones", "infos", "rewards", "new_obs", "actions", "self", "total_timesteps"):
        assert key in stop.locals, key
    assert stop.locals["self"] is model and stop.locals["dones"].shape == (n_envs,)


def test_logger_keys(tmp_path):
    model = cartpole_model(seed=0)
    model.set_logger(configure(str(tmp_path), ["csv", "log"]))
    model.learn(1000, log_interval=1)
    with open(tmp_path / "progress.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == model._episode_num >= 2  # one dump per episode with log_interval=1
    for key in ("rollout/ep_rew_mean", "train/td_error", "train/n_rules", "time/fps", "time/total_timesteps"):
        assert key in rows[-1] and rows[-1][key] != "", key
    assert float(rows[-1]["train/n_rules"]) == 81
    assert float(rows[-1]["train/td_error"]) > 0
    assert "ep_rew_mean" in (tmp_path / "log.txt").read_text()


def test_tensorboard_log(tmp_path):
    model = cartpole_model(tensorboard_log=str(tmp_path))
    model.learn(500, log_interval=1)
    events = list((tmp_path / "HFQL_1").glob("events.out.tfevents.*"))
    assert len(events) == 1 and events[0].stat().st_size > 100


def test_progress_bar(monkeypatch):
    from stable_baselines3.common.callbacks import ProgressBarCallback

    steps = []
    original = ProgressBarCallback._on_step
    monkeypatch.setattr(ProgressBarCallback, "_on_step", lambda self: steps.append(1) or original(self))
    model = HFQL("MountainCar-v0")
    model.learn(300, progress_bar=True)
    assert model.num_timesteps == 300 and len(steps) == 300  # the bar advanced once per step
    model.learn(50, progress_bar=False)
    assert len(steps) == 300


def test_evaluate_policy():
    model = cartpole_model(seed=0).learn(500)
    rewards, lengths = evaluate_policy(model, model.get_env(), n_eval_episodes=3, return_episode_rewards=True)
    assert len(rewards) == 3 and all(r >= 1 for r in rewards) and lengths == [int(r) for r in rewards]
    mean, std = evaluate_policy(model, Monitor(gym.make("CartPole-v1")), n_eval_episodes=2)
    assert np.isfinite(mean) and mean >= 1


def test_eval_callback(tmp_path):
    model = cartpole_model(seed=0)
    eval_env = Monitor(gym.make("CartPole-v1"))
    callback = EvalCallback(
        eval_env, eval_freq=300, n_eval_episodes=2, best_model_save_path=str(tmp_path), log_path=str(tmp_path)
    )
    model.learn(900, callback=callback)
    assert list(np.load(tmp_path / "evaluations.npz")["timesteps"]) == [300, 600, 900]
    best = HFQL.load(tmp_path / "best_model.zip")
    assert best.n_rules == 81


def test_stop_on_reward_threshold():
    model = cartpole_model()
    stop = StopTrainingOnRewardThreshold(reward_threshold=1.0)  # any CartPole episode reaches it
    callback = EvalCallback(
        Monitor(gym.make("CartPole-v1")), eval_freq=200, n_eval_episodes=1, callback_on_new_best=stop
    )
    model.learn(5000, callback=callback)
    assert model.num_timesteps == 200


def test_checkpoint_callback(tmp_path):
    model = HFQL("MountainCarContinuous-v0", seed=0)
    model.learn(1500, callback=CheckpointCallback(save_freq=500, save_path=str(tmp_path), name_prefix="hfql"))
    assert sorted(p.name for p in tmp_path.glob("*.zip")) == [
        "hfql_1000_steps.zip",
        "hfql_1500_steps.zip",
        "hfql_500_steps.zip",
    ]
    loaded = HFQL.load(tmp_path / "hfql_1500_steps.zip")
    assert loaded.num_timesteps == 1500
    assert th.equal(loaded.policy.q, model.policy.q)


# -- predict --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "make,single_shape,batch_shape",
    [
        (lambda: HFQL("MountainCar-v0", seed=0), (), (5,)),
        (lambda: HFQL("MountainCarContinuous-v0", seed=0), (1,), (5, 1)),
        (lambda: HFQL(Point2DEnv(), seed=0), (2,), (5, 2)),
    ],
)
def test_predict_shapes(make, single_shape, batch_shape):
    model = make().learn(500)
    obs = sample_obs(model, 5)
    action, state = model.predict(obs[0], deterministic=True)
    assert state is None
    assert action.shape == single_shape
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == batch_shape
    assert all(model.action_space.contains(a) for a in actions)
    # one observation at a time gives the same actions as the batch
    assert np.array_equal(np.stack([model.predict(o, deterministic=True)[0] for o in obs]), actions)


@pytest.mark.parametrize("env_id", ["MountainCar-v0", "MountainCarContinuous-v0"])
def test_predict_deterministic_and_exploring(env_id):
    model = HFQL(env_id, seed=0).learn(1000)
    obs = sample_obs(model, 100)
    first, _ = model.predict(obs, deterministic=True)
    model.exploration_rate = 1.0
    again, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(first, again)
    sampled = [model.predict(obs[0], deterministic=False)[0] for _ in range(50)]
    assert len({np.asarray(a).tobytes() for a in sampled}) > 1
    model.exploration_rate = 0.0
    assert np.array_equal(model.predict(obs, deterministic=False)[0], first)


def test_predict_errors():
    model = HFQL("MountainCar-v0")
    with pytest.raises(ValueError, match="tuple"):
        model.predict(gym.make("MountainCar-v0").reset())
    with pytest.raises(ValueError, match="Unexpected observation shape"):
        model.predict(np.zeros(3, dtype=np.float32))
    with pytest.raises(ValueError, match="non-finite observation"):
        model.predict(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="non-finite observation"):
        model.predict(np.array([[0.0, 0.0], [-0.5, np.inf]], dtype=np.float32))


# -- save / load ----------------------------------------------------------------------------------
def assert_same_model(a: HFQL, b: HFQL) -> None:
    assert a.n_rules == b.n_rules
    for name, tensor in a.policy.state_dict().items():
        assert th.equal(tensor, b.policy.state_dict()[name]), name
    obs = sample_obs(a, 300)
    assert np.array_equal(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])


@pytest.mark.parametrize("env_id", ["MountainCarContinuous-v0", "CartPole-v1"])  # both learn with traces
def test_save_load_continue(tmp_path, env_id):
    def make_env():
        return make_vec_env(env_id, n_envs=2)

    model = HFQL(make_env(), seed=3).learn(2000)
    model.save(tmp_path / "model.zip")
    loaded = HFQL.load(tmp_path / "model.zip", env=make_env())
    assert_same_model(model, loaded)
    assert loaded.num_timesteps == 2000 and loaded.seed == 3 and loaded.q_init == model.q_init

    # Continue both the same way: a fresh reset seeded by the model's seed, the saved rng state.
    model.set_random_seed(model.seed)
    model._last_obs = None
    model.learn(1000, reset_num_timesteps=False)
    loaded.learn(1000, reset_num_timesteps=False)
    assert loaded.num_timesteps == model.num_timesteps == 3000
    assert_same_model(model, loaded)

    # a file-like object works too
    buffer = io.BytesIO()
    loaded.save(buffer)
    buffer.seek(0)
    assert_same_model(loaded, HFQL.load(buffer))


def test_save_load_hierarchical(tmp_path):
    model = HFQL(paper_car(), variant="HFQL", max_rules=16, min_samples=5, seed=0).learn(3000)
    assert model.n_rules > 4
    model.save(tmp_path / "hfql")
    loaded = HFQL.load(tmp_path / "hfql", env=paper_car())
    assert loaded.max_rules == 16 and loaded.membership == "triangular"
    assert_same_model(model, loaded)
    loaded.learn(2000, reset_num_timesteps=False)
    assert loaded.num_timesteps == 5000
    assert 4 < loaded.n_rules <= 16


def test_set_env():
    model = HFQL(make_vec_env("MountainCarContinuous-v0", n_envs=2)).learn(300)
    new_env = make_vec_env("MountainCarContinuous-v0", n_envs=2)
    model.set_env(new_env)
    assert model.get_env() is new_env
    model.learn(300, reset_num_timesteps=False)
    assert model.num_timesteps == 600
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        model.set_env(make_vec_env("CartPole-v1", n_envs=2))
    with pytest.raises(AssertionError, match="number of environments"):  # SB3's rule: same n_envs
        model.set_env(gym.make("MountainCarContinuous-v0"))


def test_get_set_parameters():
    model = HFQL("MountainCar-v0", seed=0).learn(1000)
    params = copy.deepcopy(model.get_parameters())
    obs = sample_obs(model, 300)
    before, _ = model.predict(obs, deterministic=True)
    q_before = model.policy.q.clone()
    model.learn(3000)
    assert not th.equal(model.policy.q, q_before)
    assert not np.array_equal(model.predict(obs, deterministic=True)[0], before)
    model.set_parameters(params)
    assert th.equal(model.policy.q, q_before)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], before)
    model.learn(200)  # the kernels still write into the restored tensors
    assert not th.equal(model.policy.q, q_before)


def test_load_not_an_hfql_model(tmp_path):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(np.random.default_rng(0).bytes(256))
    with pytest.raises(ValueError, match="junk.zip.*is not an HFQL model"):
        HFQL.load(junk)

    plain = tmp_path / "plain.zip"
    with zipfile.ZipFile(plain, "w") as archive:
        archive.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="plain.zip.*is not an HFQL model"):
        HFQL.load(plain)

    DQN("MlpPolicy", "CartPole-v1", learning_starts=0).save(tmp_path / "dqn.zip")
    with pytest.raises(ValueError, match="dqn.zip.*is not an HFQL model.*DQNPolicy"):
        HFQL.load(tmp_path / "dqn.zip")

    with pytest.raises(FileNotFoundError):
        HFQL.load(tmp_path / "missing.zip")


def test_load_with_mismatched_env(tmp_path):
    HFQL("MountainCar-v0").save(tmp_path / "model.zip")
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        HFQL.load(tmp_path / "model.zip", env=cartpole_model().get_env())
    HFQL(PAPER_CAR).save(tmp_path / "box.zip")
    with pytest.raises(ValueError, match="Action spaces do not match"):
        HFQL.load(tmp_path / "box.zip", env=gym.make("sb3_hfql/PaperMountainCarDiscrete-v0"))


# -- bad input ------------------------------------------------------------------------------------
@pytest.mark.parametrize("after", [0, 5])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_observation_during_learn(after, bad):
    model = HFQL(BadValueEnv(after=after, bad=bad))
    with pytest.raises(ValueError, match="non-finite observation"):
        model.learn(100)
    assert model.num_timesteps == after


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_reward(bad):
    model = HFQL(BadValueEnv(after=3, bad=bad, in_reward=True))
    q_init = model.policy.q.clone()
    with pytest.raises(ValueError, match="non-finite reward"):
        model.learn(100)
    assert model.num_timesteps == 3
    assert th.isfinite(model.policy.q).all()
    assert not th.equal(model.policy.q, q_init)  # the first two steps did learn


# -- device ---------------------------------------------------------------------------------------
def test_device():
    for device in ("cuda", "cuda:0", th.device("cuda")):  # tests/test_dropin.py: the warning
        with pytest.warns(UserWarning, match="CPU"):
            assert HFQL("MountainCar-v0", device=device).device.type == "cpu"
    model = HFQL("MountainCar-v0")
    assert model.device.type == "cpu" and model.policy.q.device.type == "cpu"
    assert HFQL("MountainCar-v0", device="auto").device.type == "cpu"


# -- one source for the rule base's settings -----------------------------------------------------------
def test_policy_kwargs_cannot_set_the_rule_base():
    with pytest.raises(ValueError, match=r"policy_kwargs sets \['grid', 'max_rules'\].*HFQL\(\.\.\., grid=5"):
        HFQL("MountainCarContinuous-v0", policy_kwargs={"grid": 5, "max_rules": 30})


def test_the_policy_is_built_from_the_models_arguments():
    model = HFQL("MountainCarContinuous-v0", grid=5, max_rules=30, expansion_policy="td_error", seed=0)
    assert model.rule_base_config == model.policy.rule_base
    assert model.policy.grid == (5, 5) and model.policy.max_rules == 30 == model.max_rules
    assert model.hierarchical and model.expansion_settings.max_rules == 30
    model.learn(2_000)
    assert model.n_rules > 25  # the budget is the model's, so the rule base grows
    loaded_settings = model.kernel_settings
    assert loaded_settings.gamma == model.gamma


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (
            dict(variant="QL", max_rules=100),
            r"variant='QL' is a uniform grid, but max_rules=100 would make it grow",
        ),
        (dict(variant="HQL", membership="triangular"), r"variant='HQL' is crisp but membership='triangular'"),
        (dict(variant="QQL"), r"variant must be one of \['QL', 'FQL', 'HQL', 'HFQL'\], got 'QQL'"),
    ],
)
def test_variants_refuse_contradicting_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        HFQL("MountainCarContinuous-v0", **kwargs)
