"""The tuning objective of ``sb3-hfql-zoo -optimize`` (sb3_hfql.zoo): the median over seeded runs."""

from __future__ import annotations

import statistics

import gymnasium as gym
import numpy as np
import pytest

from sb3_hfql import HFQL

optuna = pytest.importorskip("optuna")
pytest.importorskip("rl_zoo3")

from sb3_hfql import zoo  # noqa: E402


def _manager(trial_seeds: int = 3, eval_episodes: int = 20):
    """An ExperimentManager of ours without the zoo's constructor (only what the objective reads)."""
    cls = zoo.experiment_manager_class(trial_seeds)
    manager = object.__new__(cls)
    manager.algo, manager._hyperparams, manager.n_actions, manager.n_envs = "hfql", {}, 0, 1
    manager.n_eval_episodes = eval_episodes
    return manager


def test_a_trial_is_scored_by_the_median_over_its_training_seeds(monkeypatch):
    manager = _manager()
    calls: list[int] = []
    by_seed = {0: 1.0, 1: 100.0, 2: 3.0}  # one seed would give 1, the mean 34.7, the median 3

    def score_seed(kwargs, seed, sampled):
        calls.append(seed)
        return by_seed[seed]

    monkeypatch.setattr(manager, "score_seed", score_seed)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(seed=0))
    study.optimize(manager.objective, n_trials=1)
    trial = study.trials[0]
    assert calls == [0, 1, 2] and trial.value == 3.0
    assert trial.user_attrs["seed_scores"] == [1.0, 100.0, 3.0]
    assert trial.user_attrs["training_seeds"] == [0, 1, 2]
    assert trial.user_attrs["eval_env_seeds"] == [zoo.TUNING_EVAL_SEED_BASE, zoo.TUNING_EVAL_SEED_BASE + 19]


def test_the_number_of_seeds_is_an_option(monkeypatch):
    manager = _manager(trial_seeds=5)
    monkeypatch.setattr(manager, "score_seed", lambda kwargs, seed, sampled: float(seed))
    study = optuna.create_study(direction="maximize")
    study.optimize(manager.objective, n_trials=1)
    assert (
        study.trials[0].user_attrs["seed_scores"] == [0.0, 1.0, 2.0, 3.0, 4.0]
        and study.trials[0].value == 2.0
    )


def test_a_poor_first_seed_can_be_pruned(monkeypatch):
    manager = _manager()
    calls: list[int] = []
    monkeypatch.setattr(manager, "score_seed", lambda kwargs, seed, sampled: calls.append(seed) or -1.0)

    class AlwaysPrune(optuna.pruners.BasePruner):
        def prune(self, study, trial):
            return True

    study = optuna.create_study(direction="maximize", pruner=AlwaysPrune())
    study.optimize(manager.objective, n_trials=1)
    assert calls == [0] and study.trials[0].state == optuna.trial.TrialState.PRUNED


class _SeedRecorder(gym.Wrapper):
    def __init__(self, env, seeds):
        super().__init__(env)
        self.seeds = seeds

    def reset(self, **kwargs):
        self.seeds.append(kwargs.get("seed"))
        return self.env.reset(**kwargs)


class _Still:
    def predict(self, obs, deterministic=False):
        return np.zeros(len(obs), dtype=np.int64), None


def test_every_evaluation_episode_resets_with_its_own_held_out_seed():
    from stable_baselines3.common.vec_env import DummyVecEnv

    seeds: list = []
    env = DummyVecEnv([lambda: _SeedRecorder(gym.make("CartPole-v1"), seeds)])
    returns = zoo.evaluate_on_seeds(_Still(), env, 12)
    # each episode starts from a seeded reset (the VecEnv's own reset at an episode's end is unseeded)
    assert seeds[0::2] == list(range(500, 512)) and seeds[1::2] == [None] * 12 and len(returns) == 12
    assert zoo.evaluate_on_seeds(_Still(), env, 12) == returns  # the same episodes every time
    two = DummyVecEnv([lambda: gym.make("CartPole-v1")] * 2)
    with pytest.raises(ValueError, match="a VecEnv of one env, got 2"):
        zoo.evaluate_on_seeds(_Still(), two, 12)


def test_tuning_argv_takes_our_flag_and_defaults_the_episodes():
    args, seeds = zoo.tuning_argv(["--env", "CartPole-v1", "-optimize", "--trial-seeds", "4"])
    assert seeds == 4 and args == ["--env", "CartPole-v1", "-optimize", "--eval-episodes", "20"]
    args, seeds = zoo.tuning_argv(["-optimize", "--trial-seeds=5", "--eval-episodes", "30"])
    assert seeds == 5 and args == ["-optimize", "--eval-episodes", "30"]
    args, seeds = zoo.tuning_argv(["--env", "CartPole-v1", "--eval-episodes", "5"])  # training: untouched
    assert seeds == zoo.DEFAULT_TRIAL_SEEDS and args == ["--env", "CartPole-v1", "--eval-episodes", "5"]
    other = ["--algo", "dqn", "-optimize", "--eval-episodes", "5"]  # another algorithm: the zoo's own
    assert zoo.tuning_argv(other) == (other, zoo.DEFAULT_TRIAL_SEEDS)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["-optimize", "--trial-seeds", "1"], "--trial-seeds must be between 3 and 100"),
        (["-optimize", "--trial-seeds", "2"], "--trial-seeds must be between 3 and 100"),
        (["-optimize", "--trial-seeds", "101"], "--trial-seeds must be between 3 and 100"),
        (["-optimize", "--trial-seeds", "three"], "--trial-seeds must be a whole number, got 'three'"),
        (["-optimize", "--trial-seeds"], "--trial-seeds needs a number of training seeds"),
        (["-optimize", "--eval-episodes", "10"], "--eval-episodes must be between 11 and 500"),
        (["-optimize", "--eval-episodes=5"], "--eval-episodes must be between 11 and 500"),
        (["-optimize", "--eval-episodes", "many"], "--eval-episodes must be a whole number, got 'many'"),
    ],
)
def test_bad_tuning_settings_are_refused(argv, message):
    with pytest.raises(ValueError, match=message):
        zoo.tuning_argv(argv)
    with pytest.raises(SystemExit, match="sb3-hfql-zoo: " + message):
        zoo.main(["--env", "CartPole-v1", *argv])


def test_the_objective_refuses_few_episodes_when_called_directly():
    manager = _manager(eval_episodes=5)
    study = optuna.create_study(direction="maximize")
    with pytest.raises(ValueError, match="--eval-episodes must be between 11 and 500"):
        study.optimize(manager.objective, n_trials=1)


def test_optimize_trains_each_trial_on_three_seeds_and_scores_held_out_episodes(tmp_path, monkeypatch):
    """End to end through the zoo: each trial's seed scores are those of seeded, reproducible runs."""
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    monkeypatch.chdir(tmp_path)
    conf = tmp_path / "conf.yml"
    conf.write_text("CartPole-v1:\n  n_timesteps: 300\n  policy: FuzzyPolicy\n")
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    zoo.main(
        [
            "--env", "CartPole-v1", "-optimize", "--conf-file", str(conf), "--n-trials", "2",
            "--eval-episodes", "11", "--sampler", "random", "--pruner", "none",
            "--storage", storage, "--study-name", "median", "-f", str(tmp_path / "logs"),
            "--seed", "7", "--verbose", "0", "--no-optim-plots",
        ]
    )  # fmt: skip
    study = optuna.load_study(study_name="median", storage=storage)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert done, [t.state for t in study.trials]
    for trial in done:
        scores = trial.user_attrs["seed_scores"]
        assert len(scores) == 3 and trial.value == statistics.median(scores)
        assert trial.user_attrs["training_seeds"] == [0, 1, 2]
    trial = done[0]
    params = zoo.convert_hfql_params(trial.params)
    for seed in (0, 2):  # the run the zoo scored, retrained here: the same score
        env = DummyVecEnv([lambda: Monitor(gym.make("CartPole-v1"))])
        model = HFQL("FuzzyPolicy", env, seed=seed, **params)
        model.learn(300)
        eval_env = DummyVecEnv([lambda: Monitor(gym.make("CartPole-v1"))])
        score = statistics.fmean(zoo.evaluate_on_seeds(model, eval_env, 11))
        assert score == pytest.approx(trial.user_attrs["seed_scores"][seed])
