"""SB3's own tests, with HFQL where they use DQN or SAC (issue 19).

Each test below follows one test of Stable-Baselines3's ``tests/`` (named in its docstring:
``test_save_load.py::test_save_load`` and so on): the same steps and SB3's assertions unchanged,
with HFQL in place of the algorithm and a tiny budget. Where a step had to change, the test says
what and why. The steps and test environments follow Stable-Baselines3's test code (Copyright (c)
2019 Antonin Raffin, MIT License: https://github.com/DLR-RM/stable-baselines3/blob/master/LICENSE).
The SB3 tests that do not apply to HFQL, by design:

test_save_load.py
  - the ``IdentityEnv(10)`` variants: the ``IdentityEnvBox`` cases run the same steps here, and
    Discrete observations run in ``test_identity_discrete``, ``test_identity_spaces`` and
    ``test_discrete_obs_space`` below (save/load of tables: tests/test_tabular.py).
  - randomising every tensor of the state dict: a rule base's structure (centres, widths,
    hierarchy, counts) is not free; the validator refuses a random one by design. ``q``, the
    learned values, is randomised instead.
  - ``device="cuda"``/``"auto"`` on a CUDA machine: HFQL runs on the CPU (numba) by design,
    with one warning; those cases are skipped when CUDA is present.
  - ``test_save_load_pytorch_var`` (SAC's ``log_ent_coef``: HFQL keeps no torch variables
    outside the policy), ``test_save_load_env_cnn`` and the ``CnnPolicy`` cases (images),
    ``test_save_load_replay_buffer`` and ``test_warn_buffer`` (replay buffers), gSDE cases,
    ``test_save_load_q_net`` (DQN's q-network), ``test_dqn_target_update_interval`` (a DQN
    setting), ``test_save_load_backward_compatible``/``clip_range_portable``/``net_arch_none``
    (PPO and network settings), ``test_open_file*`` and ``test_save_load_large_model`` (SB3's
    file helpers, not the algorithm).
test_callbacks.py
  - ``test_eval_success_logging`` (HER, Dict observations), ``test_eval_callback_vec_env``
    (``IdentityEnv``: Discrete observations, see above), the replay-buffer file of
    ``test_checkpoint_additional_info`` (no replay buffer; its VecNormalize file is checked).
test_predict.py
  - ``test_dqn_epsilon_greedy`` (DQN's own epsilon schedule; HFQL's exploration rate is tested in
    tests/test_dropin.py).
test_run.py
  - ``test_deterministic_pg``, ``test_a2c``, ``test_advantage_normalization``, ``test_ppo``,
    ``test_sac``, ``test_n_critics`` (other algorithms' options), ``test_train_freq`` and
    ``test_train_freq_fail`` (HFQL updates on every transition: no train_freq),
    ``test_warn_dqn_multi_env``, ``test_ppo_warnings`` (warnings about their own settings).
test_spaces.py
  - ``test_sde_multi_dim``
    (gSDE); the Dict observation cases of ``test_float64_action_space``;
    ``test_multidim_binary_not_supported`` (A2C's assertion); the unsupported (2, 2) Box action of
    ``test_action_spaces``: HFQL refuses it with a ValueError that names the space (our error
    standard) where SB3 asserts.
test_logger.py
  - the output-format tests (HumanOutputFormat, CSV, JSON, TensorBoard writers: SB3's logger,
    not the algorithm).
test_utils.py
  - the ``SubprocVecEnv`` case of ``test_evaluate_policy_monitors`` (the env side; process
    start-ups take over a minute, against the suite's budget), and everything but ``evaluate_policy`` (make_vec_env, Atari wrappers, noise, polyak, system
    info: SB3 utilities, not the algorithm).
test_vec_normalize.py
  - ``test_her_normalization`` (HER, Dict observations) and the env-only tests (running
    statistics, ``test_vec_env``, ``test_sync_vec_normalize``, ...: no algorithm in them).
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import tempfile
import time
import warnings
import zipfile
from collections import OrderedDict
from copy import deepcopy
from unittest import mock

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
    EveryNTimesteps,
    LogEveryNTimesteps,
    StopTrainingOnMaxEpisodes,
    StopTrainingOnNoModelImprovement,
    StopTrainingOnRewardThreshold,
)
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import IdentityEnvBox
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.utils import get_device
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_hfql import HFQL

CUDA = th.cuda.is_available()
# The devices SB3's tests load onto; HFQL runs on the CPU by design, so where SB3's get_device would
# pick CUDA the case is skipped (tests/test_dropin.py checks the warning instead).
DEVICES = [d for d in ("auto", "cpu", "cuda") if get_device(d).type == "cpu"]


# == test_save_load.py ===========================================================================
@pytest.mark.filterwarnings("ignore:HFQL runs its rule base with numba on the CPU")  # device="cuda"
def test_save_load(tmp_path):
    """test_save_load.py::test_save_load, with IdentityEnvBox(-10, 10) (SAC's env); q randomised."""
    env = DummyVecEnv([lambda: IdentityEnvBox(-10, 10)])
    model = HFQL("FuzzyPolicy", env, verbose=1)
    model.learn(total_timesteps=500)

    env.reset()
    observations = np.concatenate([env.step([env.action_space.sample()])[0] for _ in range(10)], axis=0)

    # deepcopy to avoid referencing to tensors we are about to modify
    original_params = deepcopy(model.get_parameters())
    invalid_object_params = deepcopy(original_params)
    invalid_object_params["I_should_not_be_a_valid_object"] = "and_I_am_an_invalid_tensor"
    with pytest.raises(ValueError):
        model.set_parameters(invalid_object_params, exact_match=True)
    with pytest.raises(ValueError):
        model.set_parameters(invalid_object_params, exact_match=False)

    missing_object_params = {k: v for k, v in list(original_params.items())[:-1]}
    with pytest.raises(ValueError):
        model.set_parameters(missing_object_params, exact_match=True)

    missing_state_dict_tensor_params = {}
    for object_name in original_params:
        object_params = {}
        missing_state_dict_tensor_params[object_name] = object_params
        for k, v in list(original_params[object_name].items())[:-1]:
            object_params[k] = v
    with pytest.raises(RuntimeError):
        model.set_parameters(missing_state_dict_tensor_params, exact_match=True)

    # Randomise q (SB3 randomises every tensor but the last; a rule base's structure is not free).
    random_params = {
        name: OrderedDict((k, th.rand_like(v) if k == "q" else v) for k, v in params.items())
        for name, params in original_params.items()
    }
    model.set_parameters(random_params, exact_match=False)
    new_params = model.get_parameters()
    for object_name in original_params:
        for k in original_params[object_name]:
            if k == "q":
                assert not th.allclose(original_params[object_name][k], new_params[object_name][k]), (
                    "Parameters did not change as expected."
                )
            else:
                assert th.allclose(original_params[object_name][k], new_params[object_name][k]), (
                    "Parameter changed despite not included in the loaded parameters."
                )
    params = new_params

    selected_actions, _ = model.predict(observations, deterministic=True)
    model.save(tmp_path / "test_save.zip")
    del model

    for device in DEVICES:
        model = HFQL.load(str(tmp_path / "test_save.zip"), env=env, device=device)
        assert model.device.type == get_device(device).type
        assert model.policy.device.type == get_device(device).type
        new_params = model.get_parameters()
        for object_name in new_params:
            for key in params[object_name]:
                assert new_params[object_name][key].device.type == get_device(device).type
                assert th.allclose(
                    params[object_name][key].to("cpu"), new_params[object_name][key].to("cpu")
                ), "Model parameters not the same after save and load."
        new_selected_actions, _ = model.predict(observations, deterministic=True)
        assert np.allclose(selected_actions, new_selected_actions, 1e-4)
        model.learn(total_timesteps=128)
        del model

    # Check that loading after compiling works, see GH#2137
    model = HFQL.load(tmp_path / "test_save.zip")
    model.policy = th.compile(model.policy)
    model.save(tmp_path / "test_save.zip")
    HFQL.load(tmp_path / "test_save.zip")

    os.remove(tmp_path / "test_save.zip")


def test_set_env(tmp_path):
    """test_save_load.py::test_set_env, with IdentityEnvBox."""
    env = DummyVecEnv([lambda: IdentityEnvBox(-10, 10)])
    env2 = DummyVecEnv([lambda: IdentityEnvBox(-10, 10)])
    env3 = IdentityEnvBox(-10, 10)
    env4 = DummyVecEnv([lambda: IdentityEnvBox(-10, 10) for _ in range(2)])

    model = HFQL("FuzzyPolicy", env)
    model.learn(total_timesteps=64)

    model.set_env(env2, force_reset=True)
    assert model._last_obs is None
    model.learn(total_timesteps=64, reset_num_timesteps=True)
    assert model.num_timesteps == 64

    model.set_env(env3)
    model.learn(total_timesteps=64)

    with pytest.raises(AssertionError):
        model.set_env(env4)

    model.set_env(model.get_env(), force_reset=False)
    assert model._last_obs is not None
    model.learn(total_timesteps=64, reset_num_timesteps=False)
    assert model.num_timesteps == 2 * 64

    current_env = model.get_env()
    model.save(tmp_path / "test_save.zip")
    del model
    model = HFQL.load(tmp_path / "test_save.zip", env=current_env, force_reset=False)
    assert model._last_obs is not None
    model.learn(total_timesteps=64, reset_num_timesteps=False)
    assert model.num_timesteps == 3 * 64

    del model
    model = HFQL.load(tmp_path / "test_save.zip", env=env3, force_reset=True)
    assert model._last_obs is None
    model.learn(total_timesteps=64, reset_num_timesteps=False)
    assert model.num_timesteps == 3 * 64

    del model
    model = HFQL.load(tmp_path / "test_save.zip", env=env4)
    model.learn(total_timesteps=64)
    os.remove(tmp_path / "test_save.zip")


def test_exclude_include_saved_params(tmp_path):
    """test_save_load.py::test_exclude_include_saved_params."""
    env = DummyVecEnv([lambda: IdentityEnvBox(-10, 10)])
    model = HFQL("FuzzyPolicy", env, verbose=2)
    model.save(tmp_path / "test_save", exclude=["verbose"])
    del model
    model = HFQL.load(str(tmp_path / "test_save.zip"))
    assert model.verbose != 2

    model.verbose = 2
    model.save(tmp_path / "test_save", exclude=["verbose"], include=["verbose"])
    del model
    custom_objects = dict(learning_rate=2e-5, dummy=1.0)
    model = HFQL.load(str(tmp_path / "test_save.zip"), custom_objects=custom_objects, print_system_info=True)
    assert model.verbose == 2
    assert model.learning_rate == custom_objects["learning_rate"]
    assert not hasattr(model, "dummy")
    os.remove(tmp_path / "test_save.zip")


def test_save_load_policy(tmp_path):
    """test_save_load.py::test_save_load_policy (MlpPolicy, no gSDE); q randomised, as above."""
    env = DummyVecEnv([lambda: IdentityEnvBox(-10, 10)])
    model = HFQL("FuzzyPolicy", env, verbose=1, learning_rate=1e-3)
    model.learn(total_timesteps=128)

    env.reset()
    observations = np.concatenate([env.step([env.action_space.sample()])[0] for _ in range(10)], axis=0)
    policy = model.policy
    policy_class = policy.__class__

    params = deepcopy(policy.state_dict())
    random_params = {name: th.rand_like(p) if name == "q" else p for name, p in params.items()}
    policy.load_state_dict(random_params)
    new_params = policy.state_dict()
    assert not th.allclose(params["q"], new_params["q"]), "Parameters did not change as expected."
    params = new_params

    selected_actions, _ = policy.predict(observations, deterministic=True)
    policy.save(tmp_path / "policy.pkl")
    del policy
    policy = policy_class.load(tmp_path / "policy.pkl")
    new_params = policy.state_dict()
    for key in params:
        assert th.allclose(params[key], new_params[key]), (
            "Policy parameters not the same after save and load."
        )
    new_selected_actions, _ = policy.predict(observations, deterministic=True)
    assert np.allclose(selected_actions, new_selected_actions, 1e-4)
    os.remove(tmp_path / "policy.pkl")


def test_load_invalid_object(tmp_path):
    """test_save_load.py::test_load_invalid_object (the zip rewritten with zipfile, not the zip tool)."""
    path = str(tmp_path / "hfql_pendulum.zip")
    HFQL("FuzzyPolicy", "Pendulum-v1", learning_rate=lambda _: 1.0).save(path)

    with zipfile.ZipFile(path, mode="r") as archive:
        json_data = json.loads(archive.read("data").decode())
        members = {info.filename: archive.read(info) for info in archive.infolist()}
    serialization = json_data["learning_rate"][":serialized:"]
    base64_object = base64.b64decode(serialization.encode())
    new_bytes = base64_object.replace(b"CodeType", b"CodeTyps")
    json_data["learning_rate"][":serialized:"] = base64.b64encode(new_bytes).decode()
    members["data"] = json.dumps(json_data, indent=4).encode()
    with zipfile.ZipFile(path, mode="w") as archive:
        for name, data in members.items():
            archive.writestr(name, data)

    with pytest.warns(UserWarning, match=r"custom_objects"):
        HFQL.load(path)
    with warnings.catch_warnings(record=True) as record:
        HFQL.load(path, custom_objects=dict(learning_rate=lambda _: 1.0))
    assert len(record) == 0


@pytest.mark.filterwarnings("error")
def test_no_resource_warning(tmp_path):
    """test_save_load.py::test_no_resource_warning (the algorithm's part; no replay buffer)."""
    HFQL("FuzzyPolicy", "CartPole-v1", device="cpu").save(tmp_path / "hfql_cartpole")
    HFQL.load(tmp_path / "hfql_cartpole", device="cpu")

    HFQL("FuzzyPolicy", "CartPole-v1", device="cpu").save(str(tmp_path / "hfql_cartpole"))
    HFQL.load(str(tmp_path / "hfql_cartpole"), device="cpu")

    with tempfile.TemporaryFile() as fp:
        HFQL("FuzzyPolicy", "CartPole-v1", device="cpu").save(fp)
        fp.seek(0)
        HFQL.load(fp, device="cpu")
        assert not fp.closed


def test_cast_lr_schedule(tmp_path):
    """test_save_load.py::test_cast_lr_schedule."""
    model = HFQL("FuzzyPolicy", "Pendulum-v1", learning_rate=lambda t: t * np.sin(1.0))
    assert type(model.lr_schedule(1.0)) is float
    assert np.allclose(model.lr_schedule(0.5), 0.5 * np.sin(1.0))
    model.save(tmp_path / "hfql.zip")
    model = HFQL.load(tmp_path / "hfql.zip")
    assert type(model.lr_schedule(1.0)) is float
    assert np.allclose(model.lr_schedule(0.5), 0.5 * np.sin(1.0))


# == test_callbacks.py ===========================================================================
def test_callbacks(tmp_path):
    """test_callbacks.py::test_callbacks, on Pendulum-v1 (SAC's env), and its multi-env part
    (A2C/PPO's there: HFQL supports several envs)."""
    log_folder = tmp_path / "logs/callbacks/"
    env_id = "Pendulum-v1"
    model = HFQL("FuzzyPolicy", env_id)

    checkpoint_callback = CheckpointCallback(save_freq=512, save_path=log_folder)
    eval_env = gym.make(env_id)
    callback_on_best = StopTrainingOnRewardThreshold(reward_threshold=-1200, verbose=1)
    callback_no_model_improvement = StopTrainingOnNoModelImprovement(
        max_no_improvement_evals=2, min_evals=1, verbose=1
    )
    eval_callback = EvalCallback(
        eval_env,
        callback_on_new_best=callback_on_best,
        callback_after_eval=callback_no_model_improvement,
        best_model_save_path=log_folder,
        log_path=log_folder,
        eval_freq=32,
        n_eval_episodes=1,  # SB3's 5 (fewer 200-step episodes: a quick suite)
        warn=False,
    )
    checkpoint_on_event = CheckpointCallback(save_freq=1, save_path=log_folder, name_prefix="event")
    event_callback = EveryNTimesteps(n_steps=128, callback=checkpoint_on_event)
    log_callback = LogEveryNTimesteps(n_steps=64)
    callback_max_episodes = StopTrainingOnMaxEpisodes(max_episodes=100, verbose=1)

    callback = CallbackList(
        [checkpoint_callback, eval_callback, event_callback, log_callback, callback_max_episodes]
    )
    model.learn(128, callback=callback)

    assert model.env.observation_space.contains(callback.locals["new_obs"][0])
    assert checkpoint_callback.locals["new_obs"] is callback.locals["new_obs"]
    assert event_callback.locals["new_obs"] is callback.locals["new_obs"]
    assert checkpoint_on_event.locals["new_obs"] is callback.locals["new_obs"]
    assert event_callback.num_timesteps == model.num_timesteps
    assert event_callback.n_calls == model.num_timesteps

    model.learn(128, callback=None)
    model.learn(128, callback=[checkpoint_callback, eval_callback], progress_bar=True)
    model.learn(128, callback=lambda _locals, _globals: True)

    max_episodes = 1
    n_envs = 2
    max_episode_length = 100
    envs = make_vec_env(env_id, n_envs=n_envs, seed=0, env_kwargs=dict(max_episode_steps=max_episode_length))
    model = HFQL("FuzzyPolicy", envs)
    callback_max_episodes = StopTrainingOnMaxEpisodes(max_episodes=max_episodes, verbose=1)
    callback = CallbackList([callback_max_episodes])
    model.learn(512, callback=callback)
    episodes_per_env = callback_max_episodes.n_episodes // n_envs
    assert episodes_per_env == max_episodes
    timesteps_per_env = model.num_timesteps // n_envs
    assert timesteps_per_env == max_episode_length

    if os.path.exists(log_folder):
        shutil.rmtree(log_folder)


class AlwaysFailCallback(BaseCallback):
    def __init__(self, *args, callback_false_value, **kwargs):
        super().__init__(*args, **kwargs)
        self.callback_false_value = callback_false_value

    def _on_step(self) -> bool:
        return self.callback_false_value


@pytest.mark.parametrize("callback_false_value", [False, np.bool_(0), th.tensor(0, dtype=th.bool)])
def test_callbacks_can_cancel_runs(callback_false_value):
    """test_callbacks.py::test_callbacks_can_cancel_runs (SAC's case: Pendulum-v1)."""
    assert not callback_false_value
    model = HFQL("FuzzyPolicy", "Pendulum-v1", stats_window_size=1)
    alwaysfailcallback = AlwaysFailCallback(callback_false_value=callback_false_value)
    model.learn(10, callback=alwaysfailcallback)
    assert alwaysfailcallback.n_calls == 1


def test_eval_callback_logs_are_written_with_the_correct_timestep(tmp_path):
    """test_callbacks.py::test_eval_callback_logs_are_written_with_the_correct_timestep (DQN's
    CartPole-v1; HFQL's runs are named HFQL_1)."""
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    model = HFQL("FuzzyPolicy", "CartPole-v1", tensorboard_log=tmp_path, verbose=1, seed=1)
    eval_env = gym.make("CartPole-v1")
    eval_freq = 101
    eval_callback = EvalCallback(eval_env, eval_freq=eval_freq, warn=False)
    model.learn(500, callback=eval_callback)

    acc = EventAccumulator(str(tmp_path / "HFQL_1"))
    acc.Reload()
    for event in acc.scalars.Items("eval/mean_reward"):
        assert event.step % eval_freq == 0


def test_eval_friendly_error():
    """test_callbacks.py::test_eval_friendly_error (A2C's there)."""
    train_env = VecNormalize(DummyVecEnv([lambda: gym.make("CartPole-v1")]))
    eval_env = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    _ = train_env.reset()
    original_obs = train_env.get_original_obs()
    model = HFQL("FuzzyPolicy", train_env, seed=0)
    eval_callback = EvalCallback(eval_env, eval_freq=100, warn=False)
    model.learn(100, callback=eval_callback)
    assert np.allclose(train_env.normalize_obs(original_obs), eval_env.normalize_obs(original_obs))

    wrong_eval_env = gym.make("CartPole-v1")
    eval_callback = EvalCallback(wrong_eval_env, eval_freq=100, warn=False)
    with pytest.warns(Warning):
        with pytest.raises(AssertionError):
            model.learn(100, callback=eval_callback)


def test_checkpoint_additional_info(tmp_path):
    """test_callbacks.py::test_checkpoint_additional_info (DQN's there), without the replay buffer."""
    dummy_vec_env = DummyVecEnv([lambda: gym.make("CartPole-v1")])
    env = VecNormalize(dummy_vec_env)
    checkpoint_dir = tmp_path / "checkpoints"
    checkpoint_callback = CheckpointCallback(
        save_freq=200, save_path=checkpoint_dir, save_replay_buffer=True, save_vecnormalize=True, verbose=2
    )
    model = HFQL("FuzzyPolicy", env, seed=0)
    model.learn(200, callback=checkpoint_callback)
    assert os.path.exists(checkpoint_dir / "rl_model_200_steps.zip")
    assert os.path.exists(checkpoint_dir / "rl_model_vecnormalize_200_steps.pkl")
    model = HFQL.load(checkpoint_dir / "rl_model_200_steps.zip")
    VecNormalize.load(checkpoint_dir / "rl_model_vecnormalize_200_steps.pkl", dummy_vec_env)


def test_eval_callback_chaining(tmp_path):
    """test_callbacks.py::test_eval_callback_chaining (PPO's there)."""

    class DummyCallback(BaseCallback):
        def _on_step(self):
            assert isinstance(self.parent, EvalCallback)
            assert hasattr(self.parent, "best_mean_reward")
            return True

    stop_on_threshold_callback = StopTrainingOnRewardThreshold(reward_threshold=-200, verbose=1)
    eval_callback = EvalCallback(
        gym.make("Pendulum-v1"),
        best_model_save_path=tmp_path,
        log_path=tmp_path,
        eval_freq=32,
        n_eval_episodes=1,  # SB3's 5 (a quick suite)
        deterministic=True,
        render=False,
        callback_on_new_best=CallbackList([DummyCallback(), stop_on_threshold_callback]),
        callback_after_eval=CallbackList([DummyCallback()]),
        warn=False,
    )
    model = HFQL("FuzzyPolicy", "Pendulum-v1")
    model.learn(64, callback=eval_callback)


# == test_predict.py =============================================================================
class SubClassedBox(spaces.Box):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)


class CustomSubClassedSpaceEnv(gym.Env):
    def __init__(self):
        super().__init__()
        self.observation_space = SubClassedBox(-1, 1, shape=(2,), dtype=np.float32)
        self.action_space = SubClassedBox(-1, 1, shape=(2,), dtype=np.float32)

    def reset(self, seed=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, np.random.rand() > 0.5, False, {}


def test_env():
    """test_predict.py::test_env."""
    check_env(CustomSubClassedSpaceEnv(), skip_render_check=True)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_auto_wrap(env_id):
    """test_predict.py::test_auto_wrap."""
    env = gym.make(env_id)
    model = HFQL("FuzzyPolicy", env)
    model.learn(100)


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "CartPole-v1"])
@pytest.mark.parametrize("device", ["cpu", "cuda", "auto"])
def test_predict(env_id, device):
    """test_predict.py::test_predict, with DQN's exploration check (HFQL explores as DQN)."""
    if device == "cuda" and not CUDA:
        pytest.skip("CUDA not available")
    if get_device(device).type != "cpu":
        pytest.skip("HFQL runs on the CPU by design")
    model = HFQL("FuzzyPolicy", env_id, device=device)
    assert get_device(device).type == model.policy.device.type

    env = gym.make(env_id)
    vec_env = DummyVecEnv([lambda: gym.make(env_id), lambda: gym.make(env_id)])

    obs, _ = env.reset()
    action, _ = model.predict(obs)
    assert isinstance(action, np.ndarray)
    assert action.shape == env.action_space.shape
    assert env.action_space.contains(action)

    vec_env_obs = vec_env.reset()
    action, _ = model.predict(vec_env_obs)
    assert isinstance(action, np.ndarray)
    assert action.shape[0] == vec_env_obs.shape[0]

    model.exploration_rate = 1.0
    action, _ = model.predict(obs, deterministic=False)
    assert action.shape == env.action_space.shape
    assert env.action_space.contains(action)

    action, _ = model.predict(vec_env_obs, deterministic=False)
    assert action.shape[0] == vec_env_obs.shape[0]


def test_subclassed_space_env():
    """test_predict.py::test_subclassed_space_env."""
    env = CustomSubClassedSpaceEnv()
    model = HFQL("FuzzyPolicy", env)
    model.learn(300)
    obs, _ = env.reset()
    env.step(model.predict(obs))


def test_mixing_gym_vecenv_api():
    """test_predict.py::test_mixing_gym_vecenv_api."""
    env = gym.make("CartPole-v1")
    model = HFQL("FuzzyPolicy", env)
    wrong_obs = env.reset()
    with pytest.raises(ValueError, match=r"mixing Gym API"):
        model.predict(wrong_obs)


# == test_run.py =================================================================================
def test_dqn():
    """test_run.py::test_dqn."""
    model = HFQL("FuzzyPolicy", "CartPole-v1", learning_rate=3e-4, verbose=1)
    model.learn(total_timesteps=200)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_offpolicy_multi_env(env_id):
    """test_run.py::test_offpolicy_multi_env (DQN's CartPole and SAC's Pendulum); one update per
    transition, so SB3's gradient_steps=-1 check runs for ``train_freq * n_envs`` transitions."""

    def make_env():
        env = gym.make(env_id)
        env = gym.wrappers.TimeLimit(env, 50)
        return env

    env = make_vec_env(make_env, n_envs=2)
    model = HFQL("FuzzyPolicy", env, verbose=0)
    model.learn(total_timesteps=150)

    train_freq = 3
    model = HFQL("FuzzyPolicy", env, verbose=0)
    model.learn(total_timesteps=train_freq * env.num_envs)
    assert model.logger.name_to_value["train/n_updates"] == train_freq * env.num_envs


# == test_spaces.py ==============================================================================
BOX_SPACE_FLOAT64 = spaces.Box(low=-1, high=1, shape=(2,), dtype=np.float64)
BOX_SPACE_FLOAT32 = spaces.Box(low=-1, high=1, shape=(2,), dtype=np.float32)


class DummyEnv(gym.Env):
    def __init__(self, observation_space, action_space):
        self.observation_space = observation_space
        self.action_space = action_space

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            super().reset(seed=seed)
        return self.observation_space.sample(), {}


@pytest.mark.parametrize("env", ["Pendulum-v1", "CartPole-v1"])
def test_action_spaces(env):
    """test_spaces.py::test_action_spaces (the supported cases: Box and Discrete actions)."""
    HFQL("FuzzyPolicy", env)


@pytest.mark.parametrize("obs_space", [BOX_SPACE_FLOAT32, BOX_SPACE_FLOAT64])
@pytest.mark.parametrize("action_space", [BOX_SPACE_FLOAT32, BOX_SPACE_FLOAT64])
def test_float64_action_space(obs_space, action_space):
    """test_spaces.py::test_float64_action_space (Box observations)."""
    env = DummyEnv(obs_space, action_space)
    env = gym.wrappers.TimeLimit(env, max_episode_steps=200)
    model = HFQL("FuzzyPolicy", env)
    model.learn(64)
    initial_obs, _ = env.reset()
    action, _ = model.predict(initial_obs, deterministic=False)
    assert action.dtype == env.action_space.dtype


# == test_logger.py ==============================================================================
class TimeDelayEnv(gym.Env):
    def __init__(self, delay: float = 0.01):
        super().__init__()
        self.delay = delay
        self.observation_space = spaces.Box(low=-20.0, high=20.0, shape=(4,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)

    def reset(self, seed=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        time.sleep(self.delay)
        obs = self.observation_space.sample()
        return obs, 0.0, True, False, {}


class InMemoryLogger(Logger):
    def __init__(self):
        super().__init__("", [])

    def dump(self, step: int = 0) -> None:
        pass


def test_fps_logger():
    """test_logger.py::test_fps_logger (DQN's case)."""
    logger = InMemoryLogger()
    max_fps = 1000
    env = TimeDelayEnv(1 / max_fps)
    model = HFQL("FuzzyPolicy", env, verbose=1)
    model.set_logger(logger)

    model.learn(100, log_interval=1)
    assert max_fps / 10 <= logger.name_to_value["time/fps"] <= max_fps
    model.learn(100, log_interval=1)
    assert max_fps / 10 <= logger.name_to_value["time/fps"] <= max_fps
    model.num_timesteps = 20_000
    model.learn(100, log_interval=1, reset_num_timesteps=False)
    assert max_fps / 10 <= logger.name_to_value["time/fps"] <= max_fps


def test_fps_no_div_zero():
    """test_logger.py::test_fps_no_div_zero."""
    with mock.patch("time.time", lambda: 42.0):
        with mock.patch("time.time_ns", lambda: 42.0):
            model = HFQL("FuzzyPolicy", "CartPole-v1")
            model.learn(total_timesteps=100)


@pytest.mark.parametrize("stats_window_size", [1, 42])
def test_ep_buffers_stats_window_size(stats_window_size):
    """test_logger.py::test_ep_buffers_stats_window_size."""
    model = HFQL("FuzzyPolicy", "CartPole-v1", stats_window_size=stats_window_size)
    model.learn(total_timesteps=10)
    assert model.ep_info_buffer.maxlen == stats_window_size
    assert model.ep_success_buffer.maxlen == stats_window_size


class DummySuccessEnv(gym.Env):
    """test_logger.py's DummySuccessEnv with a Box observation (its Discrete(2) one is tabular)."""

    def __init__(self, dummy_successes, ep_steps):
        self.n_steps = 0
        self.log_id = 0
        self.ep_id = 0
        self.ep_steps = ep_steps
        self.dummy_success = dummy_successes
        self.num_logs = len(dummy_successes)
        self.ep_per_log = len(dummy_successes[0])
        self.steps_per_log = self.ep_per_log * self.ep_steps
        self.action_space = spaces.Discrete(2)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(self, seed=None, options=None):
        self.n_steps = 0
        if self.ep_id == self.ep_per_log:
            self.ep_id = 0
            self.log_id = (self.log_id + 1) % self.num_logs
        return self.observation_space.sample(), {}

    def step(self, action):
        self.n_steps += 1
        truncated = self.n_steps >= self.ep_steps
        info = {}
        if truncated:
            info["is_success"] = self.dummy_success[self.log_id][self.ep_id]
            self.ep_id += 1
        return self.observation_space.sample(), 0.0, False, truncated, info


def test_rollout_success_rate():
    """test_logger.py::test_rollout_success_rate_onpolicy_algo (PPO's there)."""
    stats_window_size = 10
    dummy_successes = [[True] * 3 + [False] * 7, [True] * 5 + [False] * 5, [True] * 8 + [False] * 2]
    ep_steps = 10
    env = Monitor(DummySuccessEnv(dummy_successes, ep_steps), info_keywords=("is_success",))
    steps_per_log = env.unwrapped.steps_per_log
    model = HFQL("FuzzyPolicy", env, stats_window_size=stats_window_size, verbose=1)
    logger = InMemoryLogger()
    model.set_logger(logger)
    model.learn(total_timesteps=steps_per_log, log_interval=1)
    assert logger.name_to_value["rollout/success_rate"] == 0.3
    model.learn(total_timesteps=steps_per_log, log_interval=1)
    assert logger.name_to_value["rollout/success_rate"] == 0.5
    model.learn(total_timesteps=steps_per_log, log_interval=1)
    assert logger.name_to_value["rollout/success_rate"] == 0.8


# == test_utils.py (evaluate_policy) =============================================================
@pytest.mark.parametrize("direct_policy", [False, True])
def test_evaluate_policy(direct_policy):
    """test_utils.py::test_evaluate_policy (A2C's Pendulum-v1)."""
    model = HFQL("FuzzyPolicy", "Pendulum-v1", seed=0)
    n_steps_per_episode, n_eval_episodes = 200, 2

    def dummy_callback(locals_, _globals):
        locals_["model"].n_callback_calls += 1
        assert "observations" in locals_
        assert "new_observations" in locals_
        assert locals_["new_observations"] is not locals_["observations"]
        assert not np.allclose(locals_["new_observations"], locals_["observations"])

    assert model.policy is not None
    policy = model.policy if direct_policy else model
    policy.n_callback_calls = 0  # type: ignore[union-attr]
    _, episode_lengths = evaluate_policy(
        policy,  # type: ignore[arg-type]
        model.get_env(),  # type: ignore[arg-type]
        n_eval_episodes,
        deterministic=True,
        render=False,
        callback=dummy_callback,
        reward_threshold=None,
        return_episode_rewards=True,
    )
    n_steps = sum(episode_lengths)  # type: ignore[arg-type]
    assert n_steps == n_steps_per_episode * n_eval_episodes
    assert n_steps == policy.n_callback_calls  # type: ignore[union-attr]

    with pytest.raises(AssertionError):
        evaluate_policy(policy, model.get_env(), n_eval_episodes, reward_threshold=0.0)  # type: ignore[arg-type]

    episode_rewards, _ = evaluate_policy(
        policy,  # type: ignore[arg-type]
        model.get_env(),  # type: ignore[arg-type]
        n_eval_episodes,
        return_episode_rewards=True,
    )
    assert len(episode_rewards) == n_eval_episodes  # type: ignore[arg-type]

    eval_env = gym.make("Pendulum-v1")
    with pytest.warns(UserWarning):
        _ = evaluate_policy(policy, eval_env, n_eval_episodes)  # type: ignore[arg-type]


class ZeroRewardWrapper(gym.RewardWrapper):
    def reward(self, reward):
        return reward * 0


class AlwaysDoneWrapper(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.last_obs = None
        self.needs_reset = True

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.needs_reset = terminated or truncated
        self.last_obs = obs
        return obs, reward, True, truncated, info

    def reset(self, **kwargs):
        info = {}
        if self.needs_reset:
            obs, info = self.env.reset(**kwargs)
            self.last_obs = obs
            self.needs_reset = False
        return self.last_obs, info


@pytest.mark.parametrize("n_envs", [1, 2, 5, 7])
def test_evaluate_vector_env(n_envs):
    """test_utils.py::test_evaluate_vector_env."""
    n_eval_episodes = 6
    env = make_vec_env("CartPole-v1", n_envs)
    model = HFQL("FuzzyPolicy", "CartPole-v1", seed=0)

    class CountCallback:
        def __init__(self):
            self.count = 0

        def __call__(self, locals_, globals_):
            if locals_["done"]:
                self.count += 1

    count_callback = CountCallback()
    evaluate_policy(model, env, n_eval_episodes, callback=count_callback)
    assert count_callback.count == n_eval_episodes


@pytest.mark.parametrize("vec_env_class", [None, DummyVecEnv])
def test_evaluate_policy_monitors(vec_env_class):
    """test_utils.py::test_evaluate_policy_monitors (its SubprocVecEnv case is left out: the env
    side only, and over a minute of process start-ups importing torch and numba)."""
    n_eval_episodes = 3
    n_envs = 2
    env_id = "CartPole-v1"
    model = HFQL("FuzzyPolicy", env_id, seed=0)

    def make_eval_env(with_monitor, wrapper_class=gym.Wrapper):
        if vec_env_class is None:
            env = gym.make(env_id)
            if with_monitor:
                env = Monitor(env)
            return wrapper_class(env)
        if with_monitor:
            return vec_env_class([lambda: wrapper_class(Monitor(gym.make(env_id)))] * n_envs)
        return vec_env_class([lambda: wrapper_class(gym.make(env_id))] * n_envs)

    with np.errstate(all="raise"):  # SB3 sets np.seterr(all="raise") for the rest of its process
        eval_env = make_eval_env(with_monitor=True)
        _ = evaluate_policy(model, eval_env, n_eval_episodes)
        eval_env.close()

        eval_env = make_eval_env(with_monitor=False)
        with pytest.warns(UserWarning):
            _ = evaluate_policy(model, eval_env, n_eval_episodes)
        eval_env.close()

        eval_env = make_eval_env(with_monitor=False, wrapper_class=ZeroRewardWrapper)
        average_reward, _ = evaluate_policy(model, eval_env, n_eval_episodes, warn=False)
        assert average_reward == 0.0, "ZeroRewardWrapper wrapper for testing did not work"
        eval_env.close()

        eval_env = make_eval_env(with_monitor=True, wrapper_class=ZeroRewardWrapper)
        average_reward, _ = evaluate_policy(model, eval_env, n_eval_episodes)
        assert average_reward > 0.0, "evaluate_policy did not get reward from Monitor"
        eval_env.close()

        eval_env = make_eval_env(with_monitor=False, wrapper_class=AlwaysDoneWrapper)
        _, episode_lengths = evaluate_policy(
            model, eval_env, n_eval_episodes, return_episode_rewards=True, warn=False
        )
        assert all(length == 1 for length in episode_lengths), (
            "AlwaysDoneWrapper did not fix episode lengths to one"
        )
        eval_env.close()

        eval_env = make_eval_env(with_monitor=True, wrapper_class=AlwaysDoneWrapper)
        _, episode_lengths = evaluate_policy(model, eval_env, n_eval_episodes, return_episode_rewards=True)
        assert all(length > 1 for length in episode_lengths), (
            "evaluate_policy did not get episode lengths from Monitor"
        )
        eval_env.close()


# == test_vec_normalize.py =======================================================================
def make_env():
    return Monitor(gym.make("Pendulum-v1"))


def test_offpolicy_normalization():
    """test_vec_normalize.py::test_offpolicy_normalization (SAC/TD3's there)."""
    env = DummyVecEnv([make_env])
    env = VecNormalize(env, norm_obs=True, norm_reward=True, clip_obs=10.0, clip_reward=10.0)
    eval_env = DummyVecEnv([make_env])
    eval_env = VecNormalize(
        eval_env, training=False, norm_obs=True, norm_reward=False, clip_obs=10.0, clip_reward=10.0
    )

    model = HFQL("FuzzyPolicy", env, verbose=1)
    assert model.get_vec_normalize_env() is env
    model.set_env(eval_env)
    assert model.get_vec_normalize_env() is eval_env
    model.learn(total_timesteps=10)
    model.set_env(env)
    model.learn(total_timesteps=150)
    assert isinstance(model.get_vec_normalize_env(), VecNormalize)


# == test_deterministic.py =======================================================================
@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_deterministic_training_common(env_id):
    """test_deterministic.py::test_deterministic_training_common (DQN's CartPole, SAC's Pendulum)."""
    results: list[list] = [[], []]
    rewards: list[list] = [[], []]
    for i in range(2):
        model = HFQL("FuzzyPolicy", env_id, seed=0)
        model.learn(500)
        env = model.get_env()
        obs = env.reset()
        for _ in range(100):
            action, _ = model.predict(obs, deterministic=False)
            obs, reward, _, _ = env.step(action)
            results[i].append(action)
            rewards[i].append(reward)
    assert sum(results[0]) == sum(results[1]), results
    assert sum(rewards[0]) == sum(rewards[1]), rewards


# -- Discrete and other tabular observations (issue 19, item 7) --------------------------------------
# Patterned after SB3's test_identity.py (an identity task solved to its reward threshold) and
# test_spaces.py (MultiDiscrete/MultiBinary observations, Taxi and FrozenLake), with HFQL's QL.
TABULAR_SETTINGS = dict(
    gamma=0.5, q_init=0.0, exploration_fraction=0.5, exploration_initial_eps=1.0, exploration_final_eps=0.0
)


def test_identity_discrete():
    """test_identity.py::test_discrete: IdentityEnv(10) learned to SB3's reward threshold of 90."""
    from stable_baselines3.common.envs import IdentityEnv

    env = DummyVecEnv([lambda: IdentityEnv(10)])
    model = HFQL("FuzzyPolicy", env, seed=0, **TABULAR_SETTINGS).learn(3000)
    evaluate_policy(model, env, n_eval_episodes=20, reward_threshold=90, warn=False)
    obs = env.reset()
    assert np.shape(model.predict(obs)[0]) == np.shape(obs)


class _RandomObservations(gym.Env):
    """An env with the given observation space and a 2-D Box action (as SB3's Dummy*Space envs)."""

    def __init__(self, observation_space: spaces.Space):
        self.observation_space = observation_space
        self.action_space = spaces.Box(low=-1, high=1, shape=(2,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


@pytest.mark.parametrize(
    "observation_space",
    [spaces.MultiDiscrete([4, 3]), spaces.MultiBinary(8)],
    ids=["multidiscrete", "multibinary"],
)
def test_identity_spaces(observation_space):
    """test_spaces.py::test_identity_spaces: MultiDiscrete and MultiBinary observations learn."""
    env = gym.wrappers.TimeLimit(_RandomObservations(observation_space), 100)
    model = HFQL("FuzzyPolicy", env, gamma=0.5, seed=1).learn(total_timesteps=500)
    evaluate_policy(model, model.get_env(), n_eval_episodes=5, warn=False)


@pytest.mark.parametrize("env_id", ["Taxi-v4", "FrozenLake-v1"])
def test_discrete_obs_space(env_id):
    """test_spaces.py::test_discrete_obs_space: Discrete observations learn, predict and evaluate."""
    env = make_vec_env(env_id, n_envs=2, seed=0)
    model = HFQL("FuzzyPolicy", env, seed=0).learn(100)
    evaluate_policy(model, env, n_eval_episodes=2, warn=False)
