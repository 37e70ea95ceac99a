"""The task tables the benchmark scripts share (no script imports another).

- ``TASKS``: RobotNav, LaneKeeping, Racetrack and the mountain cars against DQN and SAC
  (benchmarks/vs_baselines.py, benchmarks/robot_nav_tuning.py);
- ``TARGETS``, ``task_for``, ``random_score``: the six classic control tasks with their goals
  (benchmarks/classic_control.py, benchmarks/defaults_sweep.py, benchmarks/zoo_tuning.py);
- ``TABULAR_TASKS``, ``evaluate_table``: FrozenLake, Taxi and CliffWalking (benchmarks/tabular.py,
  benchmarks/tabular_defaults.py).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from harness import (
    DQN_ZOO_LUNAR_LANDER,
    DQN_ZOO_MOUNTAIN_CAR,
    SAC_DEFAULTS,
    SAC_ZOO_MOUNTAIN_CAR_CONTINUOUS,
    Task,
    evaluate,
    zoo_hyperparameters,
)

from sb3_hfql.hyperparams import load_hyperparameter_file, tuned_hyperparameters

# ---------------------------------------------------------------------------------------------
# Navigation, highway and mountain-car tasks against DQN and SAC
# ---------------------------------------------------------------------------------------------
# HFQL: the tuned settings shipped in the package (hfql=None) unless a task says otherwise.
# DQN: RL Baselines3 Zoo's tuned MountainCar-v0 settings; the zoo has no DQN entry for the other
# tasks, so the two other mountain cars take the same ones and RobotNav / LaneKeeping the zoo's
# LunarLander-v3 settings (its tuned entry closest in size) with its gradient-step ratio halved.
TASKS: dict[str, Task] = {
    task.name: task
    for task in [
        Task(
            name="MountainCar",
            env_id="MountainCar-v0",
            metric="return",
            threshold=-110.0,
            threshold_note="Gymnasium's reward_threshold",
            budgets={"hfql": 150_000, "dqn": 100_000},
            hfql=None,
            dqn=DQN_ZOO_MOUNTAIN_CAR,
            sac={},
            eval_every=5_000,
            eval_episodes=20,
            final_episodes=100,
            reports_success=False,
        ),
        Task(
            name="MountainCarContinuous",
            env_id="MountainCarContinuous-v0",
            metric="return",
            threshold=90.0,
            threshold_note="Gymnasium's reward_threshold",
            budgets={"hfql": 50_000, "dqn": 30_000, "sac": 5_000},
            hfql=None,
            dqn=DQN_ZOO_MOUNTAIN_CAR,
            sac=SAC_ZOO_MOUNTAIN_CAR_CONTINUOUS,
            eval_every=2_500,
            eval_episodes=10,
            final_episodes=50,
            reports_success=False,
        ),
        Task(
            name="PaperMountainCar",
            env_id="sb3_hfql/PaperMountainCar-v0",
            metric="success",
            threshold=0.9,
            threshold_note="success rate (goal reached within 1000 steps) from random starts",
            budgets={"hfql": 100_000, "dqn": 30_000, "sac": 5_000},
            hfql=None,
            dqn=DQN_ZOO_MOUNTAIN_CAR,
            sac=SAC_ZOO_MOUNTAIN_CAR_CONTINUOUS,
            eval_every=5_000,
            eval_episodes=50,
            final_episodes=200,
            eval_max_steps=1000,
        ),
        Task(
            name="RobotNav",
            env_id="sb3_hfql/RobotNav-v0",
            metric="success",
            threshold=0.9,
            threshold_note="success rate (goal reached without collision) on held-out layouts",
            budgets={"hfql": 200_000, "dqn": 50_000, "sac": 5_000},
            hfql=None,  # benchmarks/robot_nav_tuning.py
            dqn=DQN_ZOO_LUNAR_LANDER,
            sac=SAC_DEFAULTS,
            eval_every=10_000,
            eval_episodes=30,
            final_episodes=200,
        ),
        Task(
            name="LaneKeeping",
            env_id="sb3_hfql/LaneKeeping-v0",
            metric="return",
            threshold=295.0,
            threshold_note="the registered reward_threshold",
            budgets={"hfql": 30_000, "dqn": 20_000, "sac": 5_000},
            hfql=None,  # robot_nav_tuning.py --task LaneKeeping, row 11
            dqn=DQN_ZOO_LUNAR_LANDER,
            sac=SAC_DEFAULTS,
            eval_every=500,  # episodes are 300 steps: the algorithms reach 295 within a few thousand
            eval_episodes=5,
            final_episodes=20,
        ),
    ]
}


def quick_task(task: Task) -> Task:
    """The same task with tiny budgets and evaluations (the CI smoke)."""
    return dataclasses.replace(
        task,
        budgets={algo: {"hfql": 1_000, "dqn": 500, "sac": 250}[algo] for algo in task.budgets},
        eval_every=250,
        eval_episodes=2,
        final_episodes=2,
        eval_max_steps=min(task.eval_max_steps or 200, 200),
        dqn={**task.dqn, "learning_starts": 100, "buffer_size": 1000},
        sac={**task.sac, "learning_starts": 50, "batch_size": 64, "train_freq": 1, "gradient_steps": 1},
    )


# ---------------------------------------------------------------------------------------------
# The six classic control tasks
# ---------------------------------------------------------------------------------------------
OUT_DIR = Path(__file__).resolve().parent / "results"
FINAL_EPISODES = 50
# Tuned sections that lost to the defaults on the reporting seeds and so are not in hfql.yml.
NOT_SHIPPED = OUT_DIR / "tuning" / "not_shipped.yml"
# --tuned-file: a candidate zoo-format file whose sections the "tuned" configuration runs first
# (an environment variable, so that worker processes see it too).
TUNED_FILE_VARIABLE = "CLASSIC_CONTROL_TUNED_FILE"


@dataclass(frozen=True)
class Target:
    """One task: its SB3 baseline, the issue's goals, and the zoo's published score."""

    env_id: str
    baseline: str  # "dqn" or "sac"
    goal: float  # the tuned HFQL's goal: mean final return at least this
    zoo_score: float  # RL Baselines3 Zoo's published score (benchmark.md), for the default goal
    zoo_note: str
    default_share: float  # the default HFQL's goal: this share of the way from random to zoo_score
    tuned_budget_cap: int | None = None  # None: the zoo's budget
    # Issue 18's goals (results that transfer), beside the earlier issue's above: the shipped
    # settings' mean final return (CartPole: every seed at it), and the defaults' share.
    transfer_goal: float = math.nan
    transfer_default_share: float = math.nan
    every_seed: bool = False  # the transfer goal holds for each seed, not the mean


TARGETS = {
    "CartPole": Target("CartPole-v1", "dqn", 500.0, 500.0, "DQN, 50k steps", 0.9, None, 500.0, 0.9, True),
    "Acrobot": Target("Acrobot-v1", "dqn", -80.0, -76.6, "DQN, 100k steps", 0.5, None, -85.0, 0.6),
    "MountainCar": Target("MountainCar-v0", "dqn", -101.0, -100.8, "DQN, 120k steps", 0.9, None, -105.0, 0.9),
    "MountainCarContinuous": Target(
        "MountainCarContinuous-v0", "sac", 94.0, 94.7, "SAC, 50k steps", 0.9, None, 94.0, 0.9
    ),
    "Pendulum": Target("Pendulum-v1", "sac", -180.0, -157.0, "SAC, 20k steps", 0.5, None, -200.0, 0.6),
    "LunarLander": Target(
        "LunarLander-v3", "dqn", 200.0, 154.0, "DQN, 100k steps (LunarLander-v2)", 0.5, 1_000_000, 150.0, 0.6
    ),
}


def task_for(name: str, quick: bool) -> tuple[Task, dict[str, int], dict[str, dict[str, Any]]]:
    """The harness Task of ``name``, and per configuration its budget and hyperparameters."""
    target = TARGETS[name]
    baseline, zoo_budget = zoo_hyperparameters(target.baseline, target.env_id)
    budgets = {"default": zoo_budget, "baseline": zoo_budget}
    settings: dict[str, dict[str, Any]] = {"default": {}, "baseline": baseline}
    tuned = tuned_section(target.env_id)  # None: run_job refuses the "tuned" configuration
    if tuned is not None:
        budgets["tuned"] = int(float(tuned.pop("n_timesteps", zoo_budget)))
        for key in ("policy", "n_envs"):
            tuned.pop(key, None)
        settings["tuned"] = tuned
        cap = target.tuned_budget_cap or zoo_budget
        if budgets["tuned"] > cap:
            raise SystemExit(
                f"the tuned budget of {target.env_id} ({budgets['tuned']:,}) is above its cap ({cap:,})"
            )
    task = Task(
        name=name,
        env_id=target.env_id,
        metric="return",
        threshold=target.goal,
        threshold_note="the issue's goal for the tuned HFQL",
        budgets={},
        hfql={},
        dqn=baseline if target.baseline == "dqn" else {},
        sac=baseline if target.baseline == "sac" else {},
        eval_every=max(zoo_budget // 20, 1),
        eval_episodes=10,
        final_episodes=FINAL_EPISODES,
        reports_success=False,
    )
    if quick:
        budgets = {config: min(budget, 1_000) for config, budget in budgets.items()}
        if target.baseline == "sac":
            budgets["baseline"] = 300
        small = {"learning_starts": 100, "buffer_size": 1_000}
        settings["baseline"] = {**baseline, **small, "gradient_steps": 1, "train_freq": 1}
        if target.baseline == "sac":
            settings["baseline"]["batch_size"] = 64
        task = replace(task, eval_every=250, eval_episodes=2, final_episodes=2, eval_max_steps=200)
    return task, budgets, settings


def tuned_section(env_id: str) -> dict[str, Any] | None:
    """The tuned section (with its run keys): --tuned-file's, else hfql.yml's, else the rejected one
    of not_shipped.yml."""
    candidates = os.environ.get(TUNED_FILE_VARIABLE)
    if candidates:
        sections = load_hyperparameter_file(candidates)
        if env_id in sections:
            return dict(sections[env_id])
    try:
        return tuned_hyperparameters(env_id, with_run_keys=True)
    except KeyError:
        pass
    rejected = load_hyperparameter_file(NOT_SHIPPED) if NOT_SHIPPED.exists() else {}
    return dict(rejected[env_id]) if env_id in rejected else None


def from_candidate_file(env_id: str) -> bool:
    """Whether ``tuned_section(env_id)`` comes from a --tuned-file candidate, not from hfql.yml."""
    candidates = os.environ.get(TUNED_FILE_VARIABLE)
    return bool(candidates) and env_id in load_hyperparameter_file(candidates)


def random_score(name: str, quick: bool) -> float:
    """The mean return of uniformly random actions on the final evaluation episodes."""
    task, _, _ = task_for(name, quick)

    class Random:
        def __init__(self, space: gym.Space):
            self.space = space
            self.space.seed(0)

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.array([self.space.sample() for _ in range(len(obs))]), None

    envs = [gym.make(task.env_id) for _ in range(task.final_episodes)]
    if task.eval_max_steps:
        envs = [gym.wrappers.TimeLimit(env, task.eval_max_steps) for env in envs]
    mean, _, _ = evaluate(Random(envs[0].action_space), envs)
    return mean


# --- The tabular tasks (benchmarks/tabular.py, benchmarks/tabular_defaults.py) -------------------

TABULAR_SEEDS = (100, 101, 102, 103, 104)
TABULAR_EVAL_EPISODES = 100
TABULAR_EVAL_SEED_BASE = 10_000


@dataclass(frozen=True)
class TabularTask:
    """One tabular environment and the learning settings tabular.py's two learners share."""

    env_id: str
    steps: int
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    alpha: float = 0.1
    gamma: float = 0.99
    q_init: float = 0.0
    eps_initial: float = 1.0
    eps_final: float = 0.05
    eps_fraction: float = 0.5

    def make(self) -> gym.Env:
        return gym.make(self.env_id, **self.env_kwargs)


TABULAR_TASKS: dict[str, TabularTask] = {
    "FrozenLake-v1 4x4": TabularTask("FrozenLake-v1", 100_000, {"map_name": "4x4", "is_slippery": True}),
    "FrozenLake-v1 8x8": TabularTask("FrozenLake-v1", 400_000, {"map_name": "8x8", "is_slippery": True}),
    "Taxi-v4": TabularTask("Taxi-v4", 200_000, eps_fraction=0.3),
    # the registered env has no time limit, and a greedy policy that walks into a wall never ends
    "CliffWalking-v1": TabularTask("CliffWalking-v1", 50_000, {"max_episode_steps": 200}, eps_fraction=0.3),
}


def evaluate_table(
    task: TabularTask, act: Callable[[Any], int], episodes: int, seed_base: int = TABULAR_EVAL_SEED_BASE
) -> float:
    """Mean return of ``act`` (state -> action) over ``episodes`` episodes on held-out env seeds
    ``seed_base + k``."""
    env = task.make()
    returns = []
    for k in range(episodes):
        state, _ = env.reset(seed=seed_base + k)
        total, done = 0.0, False
        while not done:
            state, reward, terminated, truncated, _ = env.step(act(state))
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))
