"""Many independent learners at once, on compiled env dynamics: the paper's protocol.

``run_batch`` trains L learners in parallel (numba ``prange``) on the paper's mountain car,
each from its own sequence of episode start states and its own random stream, and tests
each greedy policy on a set of test points every ``test_every`` episodes. It calls the
same kernels as ``HFQL.learn`` (``act_one``, ``update_one``, ``specialise``), and it builds
every learner from a template ``HFQL`` model, so one learner here and ``HFQL.learn`` on
``sb3_hfql/PaperMountainCar-v0`` with the same seed and start states learn the same q table
step for step (``tests/test_batched.py`` checks it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from sb3_hfql.envs.mountain_car import POSITION_HIGH, POSITION_LOW, mountain_car_step
from sb3_hfql.hfql import HFQL
from sb3_hfql.kernels import HOT, Learner, act_next, act_one, make_workspace, seed_state, update_one
from sb3_hfql.policies import TRAINED_BUFFERS as LEARNER_BUFFERS
from sb3_hfql.rulebase.expansion import specialise
from sb3_hfql.rulebase.geometry import N_RULES, RuleBase

ENV_ID = "sb3_hfql/PaperMountainCar-v0"


@numba.njit(cache=True)
def _clip_observation(position, velocity, obs):
    obs[0] = min(max(position, POSITION_LOW), POSITION_HIGH)
    obs[1] = velocity


@numba.njit(**HOT)
def greedy_test(rulebase, learner, ws, centres, test_points, max_steps, obs, action):
    """Greedy runs from each test point: (mean steps of the runs that reach the goal, fraction reaching it).

    obs (2,) and action (action_dim,) are scratch arrays.
    """
    reached = 0
    total_steps = 0
    for p in range(test_points.shape[0]):
        position, velocity = test_points[p, 0], test_points[p, 1]
        for step in range(max_steps):
            _clip_observation(position, velocity, obs)
            act_one(obs, rulebase, learner, ws, 0, 0.0, centres, False, action)
            position, velocity, reward, terminated = mountain_car_step(position, velocity, action[0])
            if terminated:
                reached += 1
                total_steps += step + 1
                break
    mean_steps = total_steps / reached if reached > 0 else np.nan
    return mean_steps, reached / test_points.shape[0]


@numba.njit(**HOT)
def run_episode(
    rulebase, learner, ws, settings, centres, start, alpha, epsilon, max_steps, obs, next_obs, action
):
    """One training episode from start (position, velocity); returns the steps taken."""
    position, velocity = start[0], start[1]
    _clip_observation(position, velocity, obs)
    act_one(obs, rulebase, learner, ws, 0, epsilon, centres, False, action)
    for step in range(max_steps):
        position, velocity, reward, terminated = mountain_car_step(position, velocity, action[0])
        # SB3's VecEnvs hand rewards over in float32; rounding alike keeps both paths identical.
        reward = float(np.float32(reward))
        _clip_observation(position, velocity, next_obs)
        done = terminated or step == max_steps - 1
        update_one(next_obs, reward, terminated, done, rulebase, learner, ws, 0, alpha, settings, centres)
        if done:
            return step + 1
        act_next(learner, ws, 0, epsilon, centres, False, action)
    return max_steps


@numba.njit(cache=True)
def train_learner(
    rulebase,
    learner,
    ws,
    settings,
    centres,
    starts,
    alpha,
    epsilon,
    max_episode_steps,
    hierarchical,
    expansion,
    test_points,
    test_every,
    test_max_steps,
    curve,
):
    """One learner through len(starts) episodes; returns its env steps. Writes curve (T, 2)."""
    obs = np.zeros(2)
    next_obs = np.zeros(2)
    action = np.zeros(centres.shape[1])
    env_steps = 0
    policy, mode, max_rules, n_splits, min_samples = expansion
    for episode in range(starts.shape[0]):
        if hierarchical:  # Algorithm 2, line 1
            specialise(rulebase, learner, policy, mode, max_rules, n_splits, min_samples)
        env_steps += run_episode(
            rulebase,
            learner,
            ws,
            settings,
            centres,
            starts[episode],
            alpha,
            epsilon,
            max_episode_steps,
            obs,
            next_obs,
            action,
        )
        if test_every > 0 and (episode + 1) % test_every == 0:
            row = (episode + 1) // test_every - 1
            curve[row, 0], curve[row, 1] = greedy_test(
                rulebase, learner, ws, centres, test_points, test_max_steps, next_obs, action
            )
    return env_steps


@numba.njit(cache=True, parallel=True)
def _train_all(
    kind,
    obs_low,
    obs_high,
    lattice_high,
    root_shape,
    root_strides,
    centre,
    width,
    weight,
    alive,
    child_start,
    child_count,
    child_index,
    counts,
    q,
    raw_scores,
    convergence,
    rule_stats,
    rng,
    settings,
    centres,
    starts,
    alpha,
    epsilon,
    max_episode_steps,
    hierarchical,
    expansion,
    traces,
    test_points,
    test_every,
    test_max_steps,
    curves,
    env_steps,
):
    n_dims = obs_low.shape[0]
    for lane in numba.prange(q.shape[0]):
        rulebase = RuleBase(
            kind,
            obs_low,
            obs_high,
            lattice_high,
            root_shape,
            root_strides,
            centre[lane],
            width[lane],
            weight[lane],
            alive[lane],
            child_start[lane],
            child_count[lane],
            child_index[lane],
            counts[lane],
        )
        learner = Learner(q[lane], raw_scores[lane], convergence[lane], rule_stats[lane], rng[lane])
        ws = make_workspace(1, n_dims, centre.shape[1], child_index.shape[1], q.shape[2], traces)
        env_steps[lane] = train_learner(
            rulebase,
            learner,
            ws,
            settings,
            centres,
            starts[lane],
            alpha,
            epsilon,
            max_episode_steps,
            hierarchical,
            expansion,
            test_points,
            test_every,
            test_max_steps,
            curves[lane],
        )


@dataclass
class BatchResult:
    """What run_batch measured, per learner (leading axis L)."""

    steps: np.ndarray  # mean steps to the goal over the test points that reach it (final test)
    completed: np.ndarray  # fraction of test points reaching the goal (final test)
    curve_steps: np.ndarray  # (L, T) the same, every test_every episodes
    curve_completed: np.ndarray  # (L, T)
    n_rules: np.ndarray
    env_steps: np.ndarray  # training steps taken
    seconds: float  # wall-clock of the compiled run
    model_kwargs: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(repr=False)

    @property
    def steps_per_second(self) -> float:
        return float(self.env_steps.sum() / max(self.seconds, 1e-9))

    def model(self, lane: int) -> HFQL:
        """The learned rule base of one learner as an HFQL model on the Gymnasium env."""
        model = HFQL(ENV_ID, **self.model_kwargs)
        model.policy.copy_trained({name: values[lane] for name, values in self.arrays.items()})
        return model


def run_batch(
    model_kwargs: dict[str, Any],
    starts: np.ndarray,
    seeds: np.ndarray,
    epsilon: float,
    test_points: np.ndarray,
    test_every: int = 0,
    test_max_steps: int = 1000,
    max_episode_steps: int = 10_000,
) -> BatchResult:
    """Train len(seeds) learners of ``HFQL(ENV_ID, **model_kwargs)`` on the compiled mountain car.

    :param model_kwargs: HFQL constructor arguments (rule base, learning rate as a float, gamma, ...)
    :param starts: (L, E, 2) start states (position, velocity) of each learner's E episodes
    :param seeds: (L,) seeds of each learner's exploration stream (as ``HFQL(seed=...)``)
    :param epsilon: constant per-rule exploration rate
    :param test_points: (P, 2) start states of the greedy test
    :param test_every: episodes between two greedy tests (0: only the final test)
    """
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    seeds = np.asarray(seeds, dtype=np.int64)
    n_learners, n_episodes = starts.shape[0], starts.shape[1]
    if starts.ndim != 3 or starts.shape[2] != 2 or seeds.shape != (n_learners,):
        raise ValueError(f"starts must be (L, E, 2) and seeds (L,), got {starts.shape} and {seeds.shape}")
    alpha = model_kwargs.get("learning_rate", 0.1)
    if callable(alpha):
        raise ValueError("run_batch takes a constant learning_rate (a float), not a schedule")
    template = HFQL(ENV_ID, seed=0, **model_kwargs)
    policy = template.policy
    if policy.discrete:
        raise ValueError("run_batch runs the Box-action mountain car; drop the Discrete-action settings")
    arrays = {name: np.stack([getattr(policy, name).numpy()] * n_learners) for name in LEARNER_BUFFERS}
    arrays["rng_state"] = np.stack([seed_state(int(s) & 0x7FFFFFFF).view(np.int64) for s in seeds])
    rb = policy.rulebase
    expansion = template.expansion_settings
    n_tests = n_episodes // test_every if test_every > 0 else 0
    curves = np.full((n_learners, max(n_tests, 1), 2), np.nan)
    env_steps = np.zeros(n_learners, dtype=np.int64)
    test_points = np.ascontiguousarray(test_points, dtype=np.float64)
    start = time.perf_counter()
    _train_all(
        rb.kind,
        rb.obs_low,
        rb.obs_high,
        rb.lattice_high,
        rb.root_shape,
        rb.root_strides,
        arrays["centre"],
        arrays["width"],
        arrays["weight"],
        arrays["alive"],
        arrays["child_start"],
        arrays["child_count"],
        arrays["child_index"],
        arrays["counts"],
        arrays["q"],
        arrays["raw_scores"],
        arrays["convergence"],
        arrays["rule_stats"],
        arrays["rng_state"].view(np.uint64),
        template.kernel_settings,
        policy.centres_np,
        starts,
        float(alpha),
        float(epsilon),
        int(max_episode_steps),
        template.hierarchical,
        expansion,
        template.trace_lambda > 0,
        test_points,
        int(test_every),
        int(test_max_steps),
        curves,
        env_steps,
    )
    seconds = time.perf_counter() - start
    final = np.array(
        [_final_test(template, arrays, lane, test_points, test_max_steps) for lane in range(n_learners)]
    )
    return BatchResult(
        steps=final[:, 0],
        completed=final[:, 1],
        curve_steps=curves[:, :n_tests, 0],
        curve_completed=curves[:, :n_tests, 1],
        n_rules=arrays["counts"][:, N_RULES].copy(),
        env_steps=env_steps,
        seconds=seconds,
        model_kwargs=dict(model_kwargs),
        arrays=arrays,
    )


def _final_test(template: HFQL, arrays: dict, lane: int, test_points: np.ndarray, max_steps: int):
    """The greedy test of one learner, run on the template's policy loaded with that learner."""
    policy = template.policy
    policy.copy_trained({name: values[lane] for name, values in arrays.items()})
    obs, action = np.zeros(2), np.zeros(policy.centres_np.shape[1])
    return greedy_test(
        policy.rulebase,
        policy.learner,
        policy.predict_workspace,
        policy.centres_np,
        test_points,
        max_steps,
        obs,
        action,
    )


def test_grid(n: int = 10) -> np.ndarray:
    """The paper's test points: the centres of an n x n grid of cells over the state space."""
    position = POSITION_LOW + (np.arange(n) + 0.5) * (POSITION_HIGH - POSITION_LOW) / n
    velocity = -0.07 + (np.arange(n) + 0.5) * 0.14 / n
    return np.array([(p, v) for p in position for v in velocity])


def random_starts(rng: np.random.Generator, n_episodes: int) -> np.ndarray:
    """Episode start states as the paper draws them: uniform position and velocity."""
    return np.column_stack(
        [rng.uniform(POSITION_LOW, POSITION_HIGH, n_episodes), rng.uniform(-0.07, 0.07, n_episodes)]
    )
