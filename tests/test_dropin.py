"""Issue 19: the SB3 habits that lost work or failed silently (copies, exploration, devices,
state-dict errors, logs, callback locals), asserted as SB3's own tests assert them."""

from __future__ import annotations

import copy
import io
import pickle
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_hfql import HFQL


def _equal_state(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(th.equal(a[k], b[k]) for k in a)


# -- 1. copies and unpickled policies learn into their own saved state --------------------------
@pytest.fixture(scope="module")
def pendulum():
    return HFQL("FuzzyPolicy", "Pendulum-v1", angle_inputs=None, seed=0).learn(500)  # 3 inputs: it grows


def test_deepcopy_learns_into_its_own_state(pendulum, tmp_path):
    m = pendulum
    m_state = copy.deepcopy(m.policy.state_dict())
    c = copy.deepcopy(m)
    q0 = c.policy.q.clone()
    rules0 = c.n_rules
    c.learn(3000)
    assert not th.equal(c.policy.q, q0)
    assert c.n_rules > rules0  # the copy's rule base grew (Pendulum's default is hierarchical)
    # what the copy learned is what get_parameters and save carry
    assert th.equal(c.get_parameters()["policy"]["q"], c.policy.q)
    c.save(tmp_path / "copy")
    loaded = HFQL.load(tmp_path / "copy")
    assert _equal_state(loaded.policy.state_dict(), c.policy.state_dict())
    assert loaded.n_rules == c.n_rules
    # the original did not move
    assert _equal_state(m.policy.state_dict(), m_state)


def test_unpickled_policy_acts_and_learns_on_its_tensors(pendulum):
    m = pendulum
    policy = pickle.loads(pickle.dumps(m.policy))
    assert _equal_state(policy.state_dict(), m.policy.state_dict())
    # the kernels' views share memory with the new tensors
    assert np.shares_memory(policy.learner.q, policy.q.numpy())
    assert np.shares_memory(policy.rulebase.centre, policy.centre.numpy())
    obs = np.zeros((5, 3), dtype=np.float32)
    assert np.array_equal(policy.predict(obs, deterministic=True)[0], m.predict(obs, deterministic=True)[0])
    # a model given the unpickled policy learns into it
    model = copy.deepcopy(m)
    model.policy.load_state_dict(policy.state_dict())
    q0 = model.policy.q.clone()
    model.learn(1000)
    assert not th.equal(model.policy.q, q0)
    assert th.equal(model.get_parameters()["policy"]["q"], model.policy.q)


def test_pickled_model_round_trip(pendulum):
    c = pickle.loads(pickle.dumps(pendulum))
    q0 = c.policy.q.clone()
    c.learn(1000)
    assert not th.equal(c.policy.q, q0)
    assert th.equal(c.get_parameters()["policy"]["q"], c.policy.q)


def test_load_state_dict_and_set_parameters_keep_views_bound(pendulum):
    c = copy.deepcopy(pendulum)
    other = copy.deepcopy(pendulum).learn(1000)
    c.set_parameters(other.get_parameters())
    assert _equal_state(c.policy.state_dict(), other.policy.state_dict())
    assert np.shares_memory(c.policy.learner.q, c.policy.q.numpy())
    q0 = c.policy.q.clone()
    c.learn(1000)
    assert not th.equal(c.policy.q, q0)
    assert th.equal(c.get_parameters()["policy"]["q"], c.policy.q)


# -- 2. predict(deterministic=False) explores at the model's rate, as DQN's ---------------------
def test_constant_epsilon_reaches_the_policy(tmp_path):
    model = HFQL("CartPole-v1", exploration_initial_eps=0.5, exploration_final_eps=0.5, seed=0)
    assert model.exploration_rate == 0.5
    model.learn(50)
    assert model.exploration_rate == 0.5
    obs = np.zeros((200, 4), dtype=np.float32)
    greedy, _ = model.predict(obs, deterministic=True)
    explored, _ = model.predict(obs, deterministic=False)
    assert model.policy.exploration_rate == 0.5
    assert not np.array_equal(greedy, explored)
    model.save(tmp_path / "eps")
    loaded = HFQL.load(tmp_path / "eps")
    assert loaded.exploration_rate == 0.5 and loaded.policy.exploration_rate == 0.5


def test_setting_exploration_rate_takes_effect():
    """SB3's test_predict sets ``model.exploration_rate`` for DQN."""
    model = HFQL("CartPole-v1", seed=0, exploration_initial_eps=0.0, exploration_final_eps=0.0)
    obs = np.zeros((200, 4), dtype=np.float32)
    greedy, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(model.predict(obs, deterministic=False)[0], greedy)
    model.exploration_rate = 1.0
    assert not np.array_equal(model.predict(obs, deterministic=False)[0], greedy)
    assert np.array_equal(model.predict(obs, deterministic=True)[0], greedy)


# -- 3. devices: the CPU, with one warning where SB3 would pick another ------------------------
@pytest.mark.parametrize("device", ["cuda", "cuda:0", th.device("cuda")])
def test_cuda_device_runs_on_cpu_with_one_warning(device, tmp_path):
    with pytest.warns(UserWarning, match="CPU") as record:
        model = HFQL("CartPole-v1", device=device)
    assert len([w for w in record if "CPU" in str(w.message)]) == 1
    assert model.device.type == "cpu" and model.policy.q.device.type == "cpu"
    model.save(tmp_path / "m")
    with pytest.warns(UserWarning, match="CPU") as record:
        loaded = HFQL.load(tmp_path / "m", device=device)
    assert len([w for w in record if "CPU" in str(w.message)]) == 1
    assert loaded.device.type == "cpu" and loaded.policy.q.device.type == "cpu"


def test_auto_device(monkeypatch, tmp_path):
    model = HFQL("CartPole-v1")
    model.save(tmp_path / "m")
    monkeypatch.setattr(th.cuda, "is_available", lambda: False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no CUDA: "auto" is the CPU, as SB3's get_device says
        assert HFQL("CartPole-v1", device="auto").device.type == "cpu"
        assert HFQL.load(tmp_path / "m", device="auto").device.type == "cpu"
    monkeypatch.setattr(th.cuda, "is_available", lambda: True)  # a CUDA machine
    with pytest.warns(UserWarning, match="CPU"):
        assert HFQL("CartPole-v1", device="auto").device.type == "cpu"
    with pytest.warns(UserWarning, match="CPU"):
        loaded = HFQL.load(tmp_path / "m", device="auto")
    assert loaded.policy.q.device.type == "cpu"


def test_device_that_is_no_device():
    with pytest.raises(ValueError, match="not a torch device.*cpu"):
        HFQL("CartPole-v1", device="tpu")


# -- 4. set_parameters(exact_match=True) with a missing tensor: torch's RuntimeError ---------------
def test_set_parameters_missing_tensor_is_runtime_error():
    model = HFQL("CartPole-v1")
    original = model.get_parameters()
    missing = {name: dict(list(state.items())[:-1]) for name, state in original.items()}
    with pytest.raises(RuntimeError, match="lacks the policy buffer"):
        model.set_parameters(missing, exact_match=True)
    with pytest.raises(ValueError, match="lacks the policy buffer"):  # and still a ValueError
        model.set_parameters(missing, exact_match=True)
    extra = copy.deepcopy(original)
    extra["policy"]["not_a_buffer"] = th.zeros(1)
    with pytest.raises(RuntimeError, match="not_a_buffer"):
        model.set_parameters(extra, exact_match=True)
    model.set_parameters(missing, exact_match=False)  # merged over the policy's own


def test_load_of_a_save_missing_a_tensor_names_it(tmp_path):
    model = HFQL("CartPole-v1")
    params = model.get_parameters()
    del params["policy"]["q"]
    model.save(tmp_path / "m")
    buffer = io.BytesIO()
    th.save(params["policy"], buffer)
    with zipfile.ZipFile(tmp_path / "m.zip") as source, zipfile.ZipFile(tmp_path / "bad.zip", "w") as target:
        for item in source.infolist():
            data = buffer.getvalue() if item.filename == "policy.pth" else source.read(item)
            target.writestr(item, data)
    with pytest.raises(ValueError, match="corrupted HFQL model.*lacks the policy buffer"):
        HFQL.load(tmp_path / "bad.zip")


# -- 5. logs: train/n_updates, and values recorded before the first dump ------------------------
def test_logger_has_values_before_the_first_episode_ends():
    model = HFQL("FuzzyPolicy", "CartPole-v1").learn(3)
    values = model.logger.name_to_value
    assert values != {}
    assert values["train/n_updates"] == 3
    assert values["rollout/exploration_rate"] == model.exploration_rate
    assert values["train/n_rules"] == model.n_rules


def test_n_updates_counts_transitions_over_envs():
    """SB3's test_run: with one update per transition, n_updates is the transitions collected."""
    env = DummyVecEnv([lambda: gym.make("CartPole-v1")] * 2)
    model = HFQL("FuzzyPolicy", env).learn(6)
    assert model.logger.name_to_value["train/n_updates"] == 6 * 1
    model.learn(4, reset_num_timesteps=False)
    assert model.logger.name_to_value["train/n_updates"] == 10


# -- 6. callback locals: what DQN's collect_rollouts hands its callbacks ---------------------------
class _LocalsCallback(BaseCallback):
    def __init__(self):
        super().__init__()
        self.seen: list[set[str]] = []
        self.n_steps: list[int] = []

    def _on_step(self) -> bool:
        self.seen.append(set(self.locals))
        self.n_steps.append(self.locals["n_steps"])
        assert self.locals["env"] is self.model.get_env()
        return True


@pytest.mark.parametrize("n_envs", [1, 2])
def test_callback_locals_as_dqn(n_envs):
    callback = _LocalsCallback()
    env = DummyVecEnv([lambda: gym.make("CartPole-v1")] * n_envs)
    HFQL("FuzzyPolicy", env).learn(40, callback=callback, log_interval=2)
    keys = {
        "self",
        "env",
        "callback",
        "actions",
        "new_obs",
        "rewards",
        "dones",
        "infos",
        "n_steps",
        "num_collected_steps",
        "num_collected_episodes",
        "log_interval",
        "total_timesteps",
    }
    assert all(keys <= seen for seen in callback.seen), keys - callback.seen[0]
    assert callback.n_steps == list(range(1, 40 // n_envs + 1))


# -- 9. an over-budget rule base is refused before the bounds warm-up ---------------------------
class _WideUnboundedEnv(gym.Env):
    """25 unbounded inputs; counts its steps."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(25,), dtype=np.float32)
    action_space = gym.spaces.Discrete(2)

    def __init__(self):
        self.steps = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(25, dtype=np.float32), {}

    def step(self, action):
        self.steps += 1
        return self.np_random.normal(size=25).astype(np.float32), 0.0, False, False, {}


@pytest.mark.parametrize("bounds", [None, "auto"])
def test_over_budget_rule_base_refused_before_the_warm_up(bounds):
    env = _WideUnboundedEnv()
    with pytest.raises(ValueError, match="would need .* above the limit"):
        HFQL(env, max_rules=None, grid=2, observation_bounds=bounds)  # 2^25 rules
    assert env.steps == 0


def test_long_warm_up_says_so(monkeypatch, capsys):
    import sb3_hfql.hfql

    monkeypatch.setattr(sb3_hfql.hfql, "NOTICE_AFTER_SECONDS", 0.0)
    env = _WideUnboundedEnv()
    HFQL(env, seed=0)
    assert env.steps >= 2000
    err = capsys.readouterr().err
    assert err.count("HFQL: measuring the observation bounds from 2,000 random steps") == 1
    assert "observation_bounds=(low, high)" in err


# -- 8. one line on stderr when numba really compiles HFQL's kernels ----------------------------
def _fresh_kernel(module: str):
    import numba

    def kernel(x):
        return x + 1

    kernel.__module__ = module
    return numba.njit(cache=False)(kernel)


def test_compile_notice_once_for_our_kernels_only(monkeypatch, capsys):
    from sb3_hfql import compile_notice

    monkeypatch.setattr(compile_notice.NOTICE, "shown", False)
    _fresh_kernel("someone_else.kernels")(1)
    assert compile_notice.MESSAGE not in capsys.readouterr().err  # not ours
    monkeypatch.setenv(compile_notice.VARIABLE, "0")
    _fresh_kernel("sb3_hfql.learning.kernels")(1)
    assert compile_notice.MESSAGE not in capsys.readouterr().err  # silenced
    monkeypatch.delenv(compile_notice.VARIABLE)
    kernel = _fresh_kernel("sb3_hfql.learning.kernels")
    kernel(1)
    kernel(2)  # compiled: no event
    kernel(1.5)  # a new signature compiles, but the notice was given
    _fresh_kernel("sb3_hfql.rulebase.index")(1)
    assert capsys.readouterr().err.count(compile_notice.MESSAGE) == 1


def test_no_compile_notice_from_a_warm_cache(capsys):
    """The kernels this process already compiled or loaded from numba's cache fire no event."""
    from sb3_hfql import compile_notice

    warm = HFQL("CartPole-v1", seed=0).learn(10)  # compiles or loads every kernel used below
    warm.predict(np.zeros(4, dtype=np.float32))
    shown = compile_notice.NOTICE.shown
    compile_notice.NOTICE.shown = False
    try:
        model = HFQL("CartPole-v1", seed=0).learn(10)
        model.predict(np.zeros(4, dtype=np.float32))
        assert compile_notice.MESSAGE not in capsys.readouterr().err
    finally:
        compile_notice.NOTICE.shown = shown
